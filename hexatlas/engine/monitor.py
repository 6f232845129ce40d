"""Whole-ring stability along a loaded path, per symmetry class (what the quarter cannot see).

The loaded ring is symmetric about two mirror planes (shapes.py): sigma_z, the plane p3 = 0
through the free end A of the quarter, and sigma_y, the plane p2 = 0 through the loaded
point B.  They generate D2, whose four one-dimensional classes are the parities of a
perturbation about the two planes:

    "symmetric"   even about both: the quarter model's own class
    "odd-A"       odd about the plane through A (the mid-edges under corner bend)
    "odd-B"       odd about the plane through B (the loaded points)
    "odd-AB"      odd about both

For the ring with one loop (star, daisy) these four classes hold every perturbation of
the whole ring.  For the 3-loop states the quarter is a quarter of one loop, and the four
classes are those in which the three loops move together (loop phase 1).  Every pass is
gripped at each loaded point, each grip on its own: the grips prescribe the rotation of
each pass and transmit no force (positions are free).  The grips are not tied together.
That choice decides the modes in which the passes move out of phase (loop phase
w = exp(2 pi i j/3), j = 1, 2): the force is constant along the rod (no grip transmits
one) and repeats with the phase w, so it vanishes; positions need no closure (a phase
w != 1 sums to zero over the three loops).  Each grip-to-grip piece (B' -> A -> B, symmetric
about A) is then a problem on its own, clamped at both grips, even or odd about A: the even
one is the symmetric class's own problem (its zeros are the folds), the odd one is the class
"loops-odd-A", tracked as well.  (Tied grips would let the force jump at the grips and
couple the pieces; not modelled.)

Each class is a linear problem on the same quarter with its own end conditions.  The path
is force-free, so the linearised equilibrium (the Jacobi equations of the second variation)
is the variational system of the 13 rod equations about the path's state, driven by a
constant force increment dn (global frame), with the curvature and frame increments dk, dth
(body frame) at A, dp(A) = 0:

  at A (free end, mirror sigma_z; the rod crosses it along E3):
      even: dk1, dk2, dth3 free (dk3 = dth1 = dth2 = 0);  odd: dk3, dth1, dth2 free
      (a turned free end, corner+edge, is gripped: dth = 0 and dk1, dk2, dk3 free)
  at B (loaded point, mirror sigma_y; the grip prescribes the frame): dth(B) = 0
  force and closure: the force allowed by both parities is a single component or none,
      symmetric: none; odd-A: along E2; odd-B: along E3; odd-AB: along E1,
      and its Lagrange multiplier pair is the closure of the ring in that direction,
      dp_c(B) = 0 (the other directions close by symmetry or are rigid translations).

So each class is a square system D c = 0 (3 x 3 or 4 x 4), and det D = 0 is a mode of zero
second variation: a fold or branch point of the symmetric class (det D_symmetric is, up to
a constant, the quarter problem's Jacobian in its shooting unknowns), or a symmetry-breaking
bifurcation in the others.  Starting from a planar state that is stable as a free ring (its
kn inside the range of engine/stability.py), every gripped class is stable at T = 0 (a
constraint can only stabilise), and a class stays stable until its determinant first
changes sign; that T is located by Brent's method along the path step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from numba import njit

from .bvp import reduced_rhs, rk_stage, rk_update
from .rod import PI, TWO_PI
from .continuation import CountingProblem, point_on_step
from .roots import brentq

__all__ = ["CLASSES", "SymmetryMonitor", "ClassCrossing", "first_crossings", "symmetry_breaking",
           "variational_start", "variational_shoot", "class_determinants", "path_determinants"]

CLASSES = ("symmetric", "odd-A", "odd-B", "odd-AB")
#: the global direction (0 = E1 out of plane, 1 = E2, 2 = E3) of the force a class allows
_FORCE = {"symmetric": None, "odd-A": 1, "odd-B": 2, "odd-AB": 0}
#: the columns of the left-end increment: dk1 dk2 dk3 dth1 dth2 dth3 dn_E1 dn_E2 dn_E3
_FREE_EVEN, _FREE_ODD, _FREE_GRIPPED = (0, 1, 5), (2, 3, 4), (0, 1, 2)


def _left(q):
    """L(q) with L(q) @ r = q * r (quaternion product)."""
    w, x, y, z = q
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


@njit(cache=True)
def variational_start(y0):
    """w at the left end for the general model's state y0 (13,): the base k and q, then the
    nine unit increments: dk (body), dth (body; dq = q (0, dth) / 2) and dn along E1, E2, E3
    (in body components, the rows of R(q))."""
    w = np.zeros(7 + 9 * 13)
    w[0:3] = y0[3:6]
    q0, q1, q2, q3 = y0[9], y0[10], y0[11], y0[12]
    w[3], w[4], w[5], w[6] = q0, q1, q2, q3
    for c in range(3):
        w[7 + 13 * c + 3 + c] = 1.0                                  # dk_c
    # dq = q * (0, e_c) / 2: the columns 1..3 of L(q), halved
    L = ((-q1, -q2, -q3), (q0, -q3, q2), (q3, q0, -q1), (-q2, q1, q0))
    for c in range(3):
        o = 7 + 13 * (3 + c) + 9
        for r in range(4):
            w[o + r] = 0.5 * L[r][c]
    R = ((1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
         (2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)),
         (2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)))
    for c in range(3):                                               # dn along E_c: row c of R
        o = 7 + 13 * (6 + c)
        for r in range(3):
            w[o + r] = R[c][r]
    return w


@njit(cache=True, fastmath=True)
def variational_shoot(w0, xi, k0, nsteps, a, b, Mn, RA, RB):
    """Integrate w = (k (3), q (4), then per column c of the 9 increments: dN (3), dk (3),
    dp (3), dq (4)), the variational system of rod.rhs13 about a force-free base state (the
    terms with the base force vanish), through the segments with the shooting's RK method
    and steps (the base curvature k1 jumps by the change of k0 at a joint; its increment,
    like the bending moment, is continuous).  Returns w at the loaded end.

    The right-hand side is written out inline (as in bvp.shoot7), and the columns 0..5
    (dk, dth at A: variational_start) carry no force increment: their dN stays zero along
    the rod, so it is neither integrated nor read; only the columns 6..8 (dN) have one."""
    nw = w0.shape[0]
    ns = RB.shape[0]
    w = w0.copy()
    K = np.zeros((ns, nw))
    wt = np.empty(nw)
    t = TWO_PI
    ca = t * a
    for j in range(xi.shape[0]):
        if j > 0:
            w[0] += k0[j] - k0[j - 1]
        h = 1.0 / nsteps[j]
        xj, kj = xi[j], k0[j]
        c = PI * xj
        fa = t * (b - 1.0) * xj / a
        for _ in range(nsteps[j]):
            for i in range(ns):
                rk_stage(w, K, RA, i, h, wt)
                k1, k2, k3 = wt[0], wt[1], wt[2]
                q0, q1, q2, q3 = wt[3], wt[4], wt[5], wt[6]
                A = reduced_rhs(wt, K, i, xj, kj, b, ca, fa, c, Mn)
                for col in range(9):
                    o = 7 + 13 * col
                    n1 = n2 = n3 = 0.0
                    if col >= 6:
                        n1, n2, n3 = wt[o], wt[o + 1], wt[o + 2]
                        K[i, o] = t * xj * (n2 * k3 - n3 * k2)
                        K[i, o + 1] = t * xj * (n3 * k1 - n1 * k3)
                        K[i, o + 2] = t * xj * (n1 * k2 - n2 * k1)
                    d1, d2, d3 = wt[o + 3], wt[o + 4], wt[o + 5]
                    e0, e1, e2, e3 = wt[o + 9], wt[o + 10], wt[o + 11], wt[o + 12]
                    K[i, o + 3] = (t * (b - 1.0) * (d2 * k3 + k2 * d3) + n2 / t) * xj / a
                    K[i, o + 4] = (t * (d1 * k3 + k1 * d3) - t * a * d1 * k3 - A * d3 - n1 / t) * xj / b
                    K[i, o + 5] = (t * a * d1 * k2 + A * d2 - t * b * (d1 * k2 + k1 * d2)) * xj
                    K[i, o + 6] = 2.0 * xj * (e1 * q3 + q1 * e3 + e0 * q2 + q0 * e2)
                    K[i, o + 7] = 2.0 * xj * (e2 * q3 + q2 * e3 - e0 * q1 - q0 * e1)
                    K[i, o + 8] = 4.0 * xj * (q0 * e0 + q3 * e3)
                    K[i, o + 9] = c * (-q1 * d1 - q2 * d2 - q3 * d3 - e1 * k1 - e2 * k2 - e3 * k3)
                    K[i, o + 10] = c * (q0 * d1 - q3 * d2 + q2 * d3 + e0 * k1 - e3 * k2 + e2 * k3)
                    K[i, o + 11] = c * (q3 * d1 + q0 * d2 - q1 * d3 + e3 * k1 + e0 * k2 - e1 * k3)
                    K[i, o + 12] = c * (-q2 * d1 + q1 * d2 + q0 * d3 - e2 * k1 + e1 * k2 + e0 * k3)
            rk_update(w, K, RB, h)
    return w


class SymmetryMonitor:
    """The four class determinants at a solution x of a ReducedShooting problem.

    One variational integration of the 13 rod equations per call (nine increment columns
    at A, all four classes read off it), at the problem's own resolution.

    gripped_right=False makes B a free mirror point like A (no grip): the unloaded ring,
    whose classes odd-A, odd-B and odd-AB then each hold one rigid rotation (about E2, E3
    and E1), a zero of their determinant at every kn; used to check the classes against
    the planar analysis of engine/stability.py.
    """

    def __init__(self, problem, gripped_right: bool = True):
        self.problem = problem
        self.gripped_left = bool(problem.model.left_prescribed)
        self.gripped_right = bool(gripped_right)
        #: the 3-loop states under grips at B and a free A: the out-of-phase class "loops-odd-A"
        self.loop_phases = problem.model.loops > 1 and self.gripped_right and not self.gripped_left

    @property
    def classes(self) -> tuple:
        return CLASSES + (("loops-odd-A",) if self.loop_phases else ())

    def _shoot(self, x):
        """The variational system integrated from A to B for the solution x: w at B."""
        y0 = self.problem.full_initial(np.asarray(x, float))
        return variational_shoot(variational_start(y0), *self.problem.integration_args)

    def matrices(self, x) -> dict:
        """{class: D} at the solution x (the unknowns of the reduced problem)."""
        w = self._shoot(x)                     # (k, q) at B, then the nine increment columns
        S = w[7:].reshape(9, 13).T
        # dth(B) (body) = 2 vec(conj(q) dq)
        dth = 2.0 * _left(w[3:7] * np.array([1.0, -1.0, -1.0, -1.0]))[1:] @ S[9:13]
        dk = S[3:6]
        out = {}
        for cls in CLASSES:
            odd_a, odd_b = cls in ("odd-A", "odd-AB"), cls in ("odd-B", "odd-AB")
            free = _FREE_GRIPPED if self.gripped_left else (_FREE_ODD if odd_a else _FREE_EVEN)
            cols = list(free)
            if self.gripped_right:
                rows = [dth]
            else:            # a free mirror point: the components of the other parity vanish
                rows = [dk[0:2], dth[2:3]] if odd_b else [dk[2:3], dth[0:2]]
            c = _FORCE[cls]
            if c is not None:
                cols.append(6 + c)
                rows.append(S[6 + c:7 + c, :])                         # closure dp_c(B) = 0
            out[cls] = np.vstack(rows)[:, cols]
        if self.loop_phases:
            # passes out of phase: no force, no closure, each grip-to-grip piece on its own
            out["loops-odd-A"] = dth[:, list(_FREE_ODD)]
        return out

    def determinants(self, x) -> dict:
        """{class: det D / (product of its column norms)}: the sign says which side of a
        zero of the class's second variation the point lies; the magnitude is scaled.
        (The matrices of `matrices`, assembled and factored compiled: `class_determinants`.)"""
        return {cls: float(v) for cls, v in zip(self.classes, self.determinants_along([x])[0])}

    def determinants_along(self, X) -> np.ndarray:
        """(m, len(classes)): determinants() at each solution X[i], in one compiled call
        (a path's saved points: no per-point dispatch)."""
        Y0 = self.problem.full_initials(np.array(X, dtype=float))
        return path_determinants(Y0, *self.problem.integration_args, self.gripped_left,
                                 self.gripped_right, self.loop_phases)

    def determinants_from_matrices(self, x) -> dict:
        """determinants() from `matrices` with numpy (the reference for the compiled one)."""
        out = {}
        for cls, D in self.matrices(x).items():
            norms = np.linalg.norm(D, axis=0)
            out[cls] = float(np.linalg.det(D / np.where(norms > 0, norms, 1.0)))
        return out


@njit(cache=True)
def _scaled_det(D):
    n = D.shape[0]
    M = D.copy()
    for j in range(n):
        nrm = 0.0
        for i in range(n):
            nrm += M[i, j] * M[i, j]
        nrm = math.sqrt(nrm)
        if nrm > 0.0:
            for i in range(n):
                M[i, j] /= nrm
    return np.linalg.det(M)


@njit(cache=True)
def class_determinants(w, gripped_left, gripped_right, loop_phases):
    """The scaled determinants of CLASSES (and, with loop_phases, "loops-odd-A"), in that
    order, from the variational solution w at B: SymmetryMonitor.matrices compiled."""
    S = np.empty((13, 9))
    for col in range(9):
        for r in range(13):
            S[r, col] = w[7 + 13 * col + r]
    # dth(B) (body) = 2 vec(conj(q) dq): rows 1..3 of L(conj q) times dq
    q0, q1, q2, q3 = w[3], -w[4], -w[5], -w[6]
    L = np.array([[q0, -q1, -q2, -q3], [q1, q0, -q3, q2], [q2, q3, q0, -q1], [q3, -q2, q1, q0]])
    dth = np.zeros((3, 9))
    for i in range(3):
        for col in range(9):
            acc = 0.0
            for k in range(4):
                acc += L[1 + i, k] * S[9 + k, col]
            dth[i, col] = 2.0 * acc
    nc = 5 if loop_phases else 4
    out = np.empty(nc)
    # CLASSES: symmetric (no force), odd-A (E2), odd-B (E3), odd-AB (E1)
    force = (-1, 1, 2, 0)
    for ci in range(4):
        odd_a = ci == 1 or ci == 3
        odd_b = ci == 2 or ci == 3
        if gripped_left:
            free = (0, 1, 2)
        elif odd_a:
            free = (2, 3, 4)
        else:
            free = (0, 1, 5)
        c = force[ci]
        n = 3 if c < 0 else 4
        rows = np.empty((n, 9))
        if gripped_right:
            for i in range(3):
                rows[i] = dth[i]
        elif odd_b:
            rows[0] = S[3]
            rows[1] = S[4]
            rows[2] = dth[2]
        else:
            rows[0] = S[5]
            rows[1] = dth[0]
            rows[2] = dth[1]
        if c >= 0:
            rows[3] = S[6 + c]
        D = np.empty((n, n))
        for i in range(n):
            for j in range(3):
                D[i, j] = rows[i, free[j]]
            if c >= 0:
                D[i, 3] = rows[i, 6 + c]
        out[ci] = _scaled_det(D)
    if loop_phases:
        D = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                D[i, j] = dth[i, 2 + j]
        out[4] = _scaled_det(D)
    return out


@njit(cache=True)
def path_determinants(Y0, xi, k0, nsteps, a, b, Mn, RA, RB, gripped_left, gripped_right,
                      loop_phases):
    """class_determinants at each left-end state Y0[i] (m, 13): one row per point."""
    m = Y0.shape[0]
    out = np.empty((m, 5 if loop_phases else 4))
    for i in range(m):
        w = variational_shoot(variational_start(Y0[i]), xi, k0, nsteps, a, b, Mn, RA, RB)
        out[i] = class_determinants(w, gripped_left, gripped_right, loop_phases)
    return out


@dataclass(frozen=True)
class ClassCrossing:
    """The first point of a path where a class's determinant changes sign."""

    cls: str
    theta: float
    arclength: float


def first_crossings(problem, path, opts, classes=None, tol: float = 1e-9) -> dict:
    """{class: ClassCrossing or None}: the first sign change of each class's determinant
    along `path` (a RawPath of `problem`), located by Brent's method in the pseudo-arclength of
    the step that holds it (to `tol` in arclength).

    The path's steps follow the symmetric problem, so a determinant can dip through zero
    and back between two saved points: at every saved point where a class's |det| has a
    sharp local minimum (below DIP of its larger neighbour) the two steps around it are
    searched for the minimum (golden section), and a negative minimum is a crossing."""
    mon = SymmetryMonitor(problem)
    classes = classes or mon.classes
    pts = path.points
    out = {c: None for c in classes}
    if not pts:
        return out
    f = CountingProblem(problem)
    D = mon.determinants_along([P.x for P in pts])
    for c in classes:
        d = D[:, mon.classes.index(c)].tolist()
        s0 = math.copysign(1.0, d[0])
        for i in range(1, len(pts)):
            if d[i] * s0 < 0:
                if c == "symmetric" and i == len(pts) - 1 and path.status == "snap":
                    # the branch ends at its fold, located by the continuation: that is the
                    # symmetric class's zero (the quarter's Jacobian in its unknowns is singular)
                    out[c] = ClassCrossing(c, float(pts[i].T), float(pts[i].arclength))
                else:
                    out[c] = _locate(mon, f, pts[i - 1], pts[i], c, d[i - 1], d[i], opts, tol)
                break
            if 0 < i < len(pts) - 1:
                lo = abs(d[i])
                if lo < abs(d[i - 1]) and lo < abs(d[i + 1]) \
                        and lo < DIP * max(abs(d[i - 1]), abs(d[i + 1])):
                    hit = _dip(mon, f, pts[i - 1], pts[i], pts[i + 1], c, s0, opts, tol)
                    if hit is not None:
                        out[c] = hit
                        break
    return out


#: a local minimum of |det| below this fraction of its larger neighbour is searched
DIP = 0.3


def _dip(mon, f, A, B, C, cls, s0, opts, tol):
    """Search the steps A -> B and B -> C for a sign change of `cls` (a dip through zero
    between saved points); its first crossing, or None."""
    for P, Q in ((A, B), (B, C)):
        h = float(np.linalg.norm(Q.x - P.x))
        g = 0.5 * (math.sqrt(5.0) - 1.0)
        a, b = 0.0, h
        val = lambda s: s0 * mon.determinants(point_on_step(f, P, s, opts).x)[cls]  # noqa: E731
        x1, x2 = b - g * (b - a), a + g * (b - a)
        f1, f2 = val(x1), val(x2)
        for _ in range(20):
            if min(f1, f2) < 0:
                break
            if f1 < f2:
                b, x2, f2 = x2, x1, f1
                x1 = b - g * (b - a)
                f1 = val(x1)
            else:
                a, x1, f1 = x1, x2, f2
                x2 = a + g * (b - a)
                f2 = val(x2)
        if min(f1, f2) < 0:
            s_neg, f_neg = (x1, f1) if f1 < 0 else (x2, f2)
            N = point_on_step(f, P, s_neg, opts)
            return _locate(mon, f, P, N, cls, mon.determinants(P.x)[cls], s0 * f_neg, opts, tol)
    return None


def symmetry_breaking(crossings: dict) -> ClassCrossing | None:
    """The first crossing of a class the quarter cannot see (odd-A, odd-B, odd-AB) that
    comes before the symmetric class's own (a fold or branch point), or None."""
    sym = crossings.get("symmetric")
    found = [c for k, c in crossings.items() if k != "symmetric" and c is not None
             and (sym is None or c.arclength < sym.arclength)]
    return min(found, key=lambda c: c.arclength) if found else None


def _locate(mon, f, A, B, cls, dA, dB, opts, tol) -> ClassCrossing:
    """The sign change of `cls`'s determinant between A (value dA) and B (value dB, of the
    other sign) on the step A -> B, to `tol` in arclength along the step: Brent's method
    on the determinant as a function of the distance along the step, which is smooth
    there (about 6-10 corrections, where bisection took ~27)."""
    h = float(np.linalg.norm(B.x - A.x))
    seen = {0.0: A, h: B}

    def det(s):
        if s == 0.0:
            return dA
        if s == h:
            return dB
        P = seen[s] = point_on_step(f, A, s, opts)
        return mon.determinants(P.x)[cls]

    s = brentq(det, 0.0, h, xtol=tol, rtol=4 * np.finfo(float).eps, maxiter=200)
    P = seen.get(s) or point_on_step(f, A, s, opts)
    return ClassCrossing(cls, float(P.x[-1]), float(P.arclength))
