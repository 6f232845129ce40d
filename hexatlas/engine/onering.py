"""One ring, many states: the quarter model of a state of a rod made in another state.

A physical ring is one rod with one natural-curvature field.  The quarter models of
states.py (the paper's convention) give each state's corners the natural curvature that
makes *that* state's moment uniform, so the "same" ring is a slightly different rod in each
state.  Here the rod is fixed once, by the state it is made in (`made_in`), and every other
state is the planar equilibrium of that rod.

Orientation.  Curvatures are measured in one physical (material) frame of the rod, the one in
which its edges' natural curvature is the ring's kn in the paper's Section 4 convention (the
star, the daisy and the "8" of one ring share kn; its 3-loop line carries -kn).  A state's
quarter model measures curvature in its own frame, k_model = ORIENTATION[state] * k_material:

    state   edge k0 (model)   ORIENTATION   edge (material)   corner (material)
    star        -1/3              -1            +1/3              -kc
    daisy       +2/3              +1            +2/3              -kc
    line          0               -1              0               -kc
    eight        +1               +1             +1               -kc

so in the material frame every state's corners turn the same way (-kc): the table's corner
signs are the orientation flips, not different corners.

The rod made in S0 at ring curvature kn (material frame):
    edges   n_e = kn
    corners n_c = -kc - c0,   c0 = E0 - kn  (E0 the S0 edge curvature above),
the corner curvature that makes S0's moment uniform (its moment is 2 pi a c0 everywhere).

State S of that rod, planar and force-free: the moment is uniform, so every segment's
curvature is n_i + c with one constant c, fixed by closure, the quarter's total turning
(+1/4 in units of 2 pi in the S model frame, the ideal quarter's turning):

    sum_i l_i * ORIENTATION[S] * (n_i + c) = turning
    =>  c = (ORIENTATION[S] * turning - sum_i l_i n_i) / Lq.

For the four states this is c = (c_ideal + lc * c0) / (1 + lc), c_ideal = E_S - kn, lc = pi r/L:
edges and corners move by lc (c0 - c_ideal) / (1 + lc) = O(r/L) from the ideal geometry.  In
the S model: k0_i = ORIENTATION[S] (n_i + c) and the stored moment Mn = 2 pi a ORIENTATION[S] c
is again the same in every segment, so the energy formula of model.md holds unchanged, and
U(T = 0) = loops * 8 pi^2 a c^2 Lq.  For S = S0, c = c0 and the model is the paper's.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

__all__ = ["ORIENTATION", "RING_STATES", "state_kn", "ring_kn", "one_ring_model",
           "material_natural_curvature", "stability_state", "lowest_eigenvalue", "critical_kn"]

#: k_model = ORIENTATION[state] * k_material (see the module docstring)
ORIENTATION = {"star": -1.0, "daisy": 1.0, "line": -1.0, "eight": 1.0,
               # the states of Fig. 4: state 1 carries kn negated inside, as the star
               "six-circle-in": -1.0, "six-circle-out": 1.0, "six-loop-8": 1.0}
#: the states the transition graph and the design windows built on the one-ring model
#: cover (the four basic ones; the Fig. 4 states have a one-ring model but no graph yet)
RING_STATES = ("star", "daisy", "line", "eight")


def _check(state: str):
    if state not in ORIENTATION:
        raise ValueError(f"the one-ring model is not defined for state {state!r}; "
                         f"it covers {', '.join(ORIENTATION)}")


def state_kn(state: str, kn_ring: float) -> float:
    """The kn `state` takes (its paper convention) for a ring of natural curvature kn_ring
    (Section 4 convention): the star, the daisy and the "8" take it as it is, the 3-loop line
    takes -kn_ring (model.md)."""
    return -kn_ring if state == "line" else kn_ring


def ring_kn(state: str, kn_state: float) -> float:
    """Inverse of `state_kn` (it is an involution)."""
    return state_kn(state, kn_state)


def material_natural_curvature(made_in: str, kn_ring: float, ring) -> tuple[float, float]:
    """(edge, corner) natural curvature, material frame, of the rod made in `made_in`."""
    from .states import quarter_model
    _check(made_in)
    m0 = quarter_model(made_in, "corner", state_kn(made_in, kn_ring), ring)
    s0 = ORIENTATION[made_in]
    c0 = s0 * (m0.edge_k0 - m0.kn_model)            # material shift of the made-in state
    k_corner = m0.k0[list(m0.kinds).index("corner")]
    return float(kn_ring), float(s0 * k_corner - c0)


def one_ring_model(model, made_in: str):
    """`model` (a paper-convention QuarterModel of state S) rebuilt as the planar equilibrium
    of the rod made in `made_in` (same ring, same ring kn)."""
    _check(model.state)
    s = ORIENTATION[model.state]
    kn = s * model.kn_model                          # the ring's kn (material edge natural)
    n_edge, n_corner = material_natural_curvature(made_in, kn, model.ring)
    n = np.array([n_corner if k == "corner" else n_edge for k in model.kinds])
    turning = float(np.dot(model.xi, model.k0))      # the ideal quarter's turning (1/4)
    c = (s * turning - float(np.dot(model.xi, n))) / model.length
    k0 = s * (n + c)
    edge_k0 = float(s * (n_edge + c))
    Mn = 2.0 * math.pi * model.a * s * c
    extra = dict(model.extra)
    extra.update(one_ring_shift=float(c), ideal_shift=float(s * (model.edge_k0 - model.kn_model)),
                 natural_edge=n_edge, natural_corner=n_corner)
    return replace(model, k0=k0, edge_k0=edge_k0, Mn=Mn, made_in=made_in, extra=extra)


def stability_state(model):
    """The whole-ring planar state of a quarter model (paper or one-ring) for the stability
    analysis (engine/stability.py): one cell (half edge, corner, half edge) with the model's
    own edge and corner curvatures and its uniform moment.  For a paper model this is
    stability.planar_state."""
    from .stability import CELLS, PlanarState
    kinds = list(model.kinds)
    e, c = model.k0[kinds.index("edge")], model.k0[kinds.index("corner")]
    lc = model.ring.corner_length
    two_pi = 2.0 * math.pi
    segs = ((0.5, two_pi * float(e)), (lc, two_pi * float(c)), (0.5, two_pi * float(e)))
    turning = int(round(CELLS * (e + lc * c)))
    if abs(CELLS * (e + lc * c) - turning) > 1e-9 or turning < 1:
        raise ValueError(f"{model.state} is not a closed planar ring of six cells")
    return PlanarState(state=model.state, kn=float(model.kn), a=model.a, b=model.b,
                       m0=float(model.Mn), segs=segs, cusp=False, turning=turning)


def lowest_eigenvalue(state: str, kn: float, ring=None, made_in: str | None = None, n: int = 12) -> float:
    """The lowest out-of-plane eigenvalue of the whole ring's second variation (every Bloch
    class, rigid modes removed) at the planar `state` (kn in its convention), of the ring made
    in `made_in` (None: the paper's per-state corners).  > 0: stable (in the plane the second
    variation is int a theta1'^2 >= 0, so only out-of-plane modes can destabilise).  n:
    collocation points per segment (12: ~1e-7 relative to n = 16 near the paper's limits)."""
    from .stability import CLASSES, class_eigenvalues
    from .states import quarter_model
    ps = stability_state(quarter_model(state, "corner", kn, ring, made_in=made_in))
    return float(min(class_eigenvalues(ps, m, "out", 1, n)[0] for m in CLASSES))


def critical_kn(state: str, m: int, kn_guess: float, ring=None, made_in: str | None = None,
                halfwidth: float = 0.08, step: float = 0.005) -> float | None:
    """The kn (state's convention) nearest kn_guess where the whole ring's Bloch class m has a
    neutral mode (stability.class_determinant = 0) at the planar `state` of the ring made in
    `made_in`: a stability limit of that rod.  Searched outwards from kn_guess in `step`s up
    to `halfwidth`, then located by Brent's method; None when no sign change is found."""
    from .roots import brentq

    from .stability import class_determinant
    from .states import quarter_model

    def f(k):
        return class_determinant(stability_state(quarter_model(state, "corner", k, ring, made_in=made_in)), m)
    f0 = f(kn_guess)
    if f0 == 0.0:
        return float(kn_guess)
    for i in range(1, int(round(halfwidth / step)) + 1):
        for x in (kn_guess - i * step, kn_guess + i * step):
            fx = f(x)
            if fx == 0.0 or fx * f0 < 0:
                lo, hi = sorted((x, kn_guess + (i - 1) * step * (1 if x > kn_guess else -1)))
                return float(brentq(f, lo, hi, xtol=1e-12, rtol=4 * np.finfo(float).eps, maxiter=200))
    return None
