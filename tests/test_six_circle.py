"""The states of the paper's Fig. 4: the two 6-circle hexagrams and the 6-loop "8".

Quarter models, their end frame (quarter turns), planar energies, closure of the whole
ring, classification, the spontaneous release of the unstable star and the transitions
among the three at kn = 1.5."""
import math

import numpy as np
import pytest

from conftest import assert_close
from hexatlas.engine.bvp import FullShooting, ReducedShooting, target_quaternion
from hexatlas.engine.classify import classify_features, loop_overlap, shape_features
from hexatlas.engine.continuation import ContinuationOptions, continue_path, correct_at
from hexatlas.engine.shapes import quarter_shape, ring_centreline
from hexatlas.engine.states import STATE_NAMES, STRESS_FREE_KN, quarter_model

NEW = ("six-circle-in", "six-circle-out", "six-loop-8")
#: (edge k0 in the model, corner sign, loops, quarter turns, ring turning number, radius / R)
GEOMETRY = {"six-circle-in": (-5 / 3, +1, 1, -7, 7, 1 / 5),
            "six-circle-out": (4 / 3, -1, 1, 5, 5, 1 / 4),
            "six-loop-8": (2.0, -1, 3, 3, 9, 1 / 6)}


@pytest.mark.parametrize("state", NEW)
@pytest.mark.parametrize("load", ["corner", "edge", "corner+edge"])
def test_quarter_model_geometry(state, load):
    """Edges of curvature L kappa/2pi = 5/3, 4/3, 2 are circles of radius R/5, R/4, R/6 with
    R = 3L/2pi; corners keep their sign convention; the quarter turns by -7/4, +5/4 and
    (one loop of three) +3/4 of a turn."""
    k0, sign, loops, turns, _, radius = GEOMETRY[state]
    m = quarter_model(state, load, 1.5)
    R = 3.0 / (2.0 * math.pi)
    edges = [k for k, kind in zip(m.k0, m.kinds) if kind == "edge"]
    corners = [k for k, kind in zip(m.k0, m.kinds) if kind == "corner"]
    assert all(k == k0 for k in edges)
    assert abs(1.0 / (2.0 * math.pi * abs(k0)) - radius * R) < 1e-15
    assert all(np.sign(k) == sign for k in corners)
    assert m.loops == loops and m.quarter_turns == turns
    assert float(np.sum(m.xi[np.array(m.kinds) == "edge"])) == (1.5 if loops == 1 else 0.5)


def _ring_by_arcs(m, units):
    """Integrate the planar ring (one loop for the 3-loop models) exactly, arc by arc, from
    the quarter's left end (a mid-edge), in half edges and half corners: `units` times
    (half edge, half corner, half corner, half edge).  Returns the points after each piece
    in the complex coordinate w = p3 + i (y0 - p2) (the tangent is exp(i phi), phi turning
    from E3 towards -E2 as a positive k1 does) and the total turning phi."""
    edge_k, corner_k, lc = m.k0[0], m.k0[1], m.ring.corner_length
    pieces = [(0.5, edge_k), (0.5 * lc, corner_k), (0.5 * lc, corner_k), (0.5, edge_k)] * units
    z, phi, pts = 0.0 + 0.0j, 0.0, [0.0j]
    for l, k in pieces:
        dphi = 2.0 * math.pi * k * l
        z += (np.exp(1j * (phi + dphi)) - np.exp(1j * phi)) / (1j * 2.0 * math.pi * k)
        phi += dphi
        pts.append(z)
    return np.array(pts), phi


@pytest.mark.parametrize("state", NEW + ("star", "daisy"))
def test_planar_whole_ring_closes_with_the_quarters_symmetry(state):
    """The planar ring integrated arc by arc (6 edges and 6 corners; the 6-loop "8": two per
    loop, three loops) closes on itself, turns by the turning number, passes the quarter
    boundaries on the two mirror planes, and coincides with the ring the shapes module
    builds from the quarter by the mirrors."""
    m = quarter_model(state, "corner", 1.5)
    units = 6 if m.loops == 1 else 2
    pts, phi = _ring_by_arcs(m, units)
    expect_turns = GEOMETRY.get(state, (None, None, None, None, 1))[4]
    assert abs(abs(phi) / (2.0 * math.pi) * m.loops - expect_turns) < 1e-9
    assert abs(pts[-1] - pts[0]) < 1e-12                      # closes: position
    assert abs(math.remainder(phi, 2 * math.pi)) < 1e-9       # and tangent
    nq = 6 if m.loops == 1 else 2                              # pieces in a quarter
    assert abs(phi - 4 * nq / (6 if m.loops == 1 else 2) * m.quarter_turns * math.pi / 2) < 1e-9
    # the quarter's loaded end lies on the plane p2 = 0 through the centre, where the
    # shooting puts it (the left end at p2 = y0) ...
    p = ReducedShooting(m, 8)
    Y, _, _ = p.trajectory(p.planar_start(), 64)
    y0 = Y[0, 7]
    assert abs(pts[nq].imag - y0) < 1e-10
    assert abs(pts[nq].real - Y[-1, 8]) < 1e-10
    # ... and the half ring ends at the left end's mirror image (0, -y0, 0)
    assert abs(pts[2 * nq] - 2j * y0) < 1e-10
    # the mirror-built centreline lies on the arcs' ring: every node of the exact ring is
    # within the quadrature error of it
    P, _ = ring_centreline(quarter_shape(p, p.planar_start(), 64), 1)
    W = P[:, 2] + 1j * (y0 - P[:, 1])
    # every edge-corner joint of the exact ring has a mirror-built node at the same place
    joints = pts[[i for i in range(len(pts) - 1) if i % 4 in (1, 3)]]
    d = np.min(np.abs(joints[:, None] - W[None, :]), axis=1)
    assert d.max() < 1e-9, d.max()


@pytest.mark.parametrize("state", NEW)
@pytest.mark.parametrize("kn", [1.0, 1.5, 2.5])
def test_planar_energy_is_analytic_and_zero_when_stress_free(state, kn):
    """U L/GJ = (a/2) (2 pi (k_edge - kn_model))^2 x the whole rod's length (6 + 6 lc), for
    the moment is uniform; it is exactly zero at the stress-free kn = 5/3, 4/3, 2, and the
    shooting's energy at T = 0 agrees."""
    m = quarter_model(state, "corner", kn)
    lc = m.ring.corner_length
    kn_model = -kn if state == "six-circle-in" else kn
    U = 0.5 * m.a * (2.0 * math.pi * (GEOMETRY[state][0] - kn_model)) ** 2 * (6.0 + 6.0 * lc)
    assert m.energy_initial == pytest.approx(U, rel=1e-13)
    p = ReducedShooting(m, 5)
    assert p.evaluate(p.planar_start())[4] == pytest.approx(U, rel=1e-12)
    free = quarter_model(state, "edge", STRESS_FREE_KN[state])
    assert free.Mn == 0.0 and free.energy_initial == 0.0
    assert STRESS_FREE_KN[state] == {"six-circle-in": 5 / 3, "six-circle-out": 4 / 3, "six-loop-8": 2.0}[state]


def test_states_one_and_two_store_the_same_energy_midway():
    """At kn = 1.5 the two 6-circle hexagrams are equally far from stress-free (1/6), and
    so are the 3-loop and the 6-loop "8" (1/2): equal planar energies."""
    e = {s: quarter_model(s, "corner", 1.5).energy_initial for s in ("six-circle-in", "six-circle-out", "eight", "six-loop-8")}
    assert e["six-circle-in"] == pytest.approx(e["six-circle-out"], rel=1e-14)
    assert e["eight"] == pytest.approx(e["six-loop-8"], rel=1e-14)


@pytest.mark.parametrize("T", [0.0, 0.7, 2.0, math.pi])
def test_target_quaternion_by_quarter_turns(T):
    """turns = 1 is the four basic states' frame; 5 and -7 are the same frame (q or -q);
    3 has the tangent along +E2; in every case the tangent stays put as T turns the
    section about it, and the section is turned by T from the planar frame."""
    def tangent(q):
        q0, q1, q2, q3 = q
        return 2 * np.array([q1 * q3 + q0 * q2, q2 * q3 - q0 * q1, q0 * q0 + q3 * q3 - 0.5])

    def normal(q):                       # e1 in the global frame
        q0, q1, q2, q3 = q
        return 2 * np.array([q0 * q0 + q1 * q1 - 0.5, q1 * q2 + q0 * q3, q1 * q3 - q0 * q2])

    c, s = math.cos(T / 2), math.sin(T / 2)
    assert_close(target_quaternion(T, 1), np.array([c, c, s, -s]) / math.sqrt(2), atol=1e-15)
    assert_close(target_quaternion(T, 5), -target_quaternion(T, 1), atol=1e-15)
    assert_close(target_quaternion(T, -7), target_quaternion(T, 1), atol=1e-15)
    assert_close(tangent(target_quaternion(T, 1)), [0, -1, 0], atol=1e-15)
    assert_close(tangent(target_quaternion(T, 3)), [0, 1, 0], atol=1e-15)
    for turns in (1, 3):
        n = normal(target_quaternion(T, turns))
        assert abs(n[0] - math.cos(T)) < 1e-15          # e1 leaves the ring's normal by T


def test_six_loop_eight_full_model_agrees_and_energy_derivative(opts):
    """The 6-loop "8" (quarter turns 3, tangent +E2 at the loaded end): along a bent path
    the general 13-unknown model with zero force solves the same end conditions, and
    dU/dT = 2 M (the body-frame turn keeps the moment's sign)."""
    m = quarter_model("six-loop-8", "corner", 1.5)
    red = ReducedShooting(m, 8)
    full = FullShooting(m, 8)
    o = ContinuationOptions(newton_tol=1e-12, event_tol=1e-12, T_end=1.2)
    raw = continue_path(red, red.planar_start(), o)
    assert raw.status == "reached_end", raw.message
    for P in raw.points[2::3]:
        xf = full.from_reduced(P.x, red)
        H, J, M, dM, U = full.evaluate(xf)
        assert np.abs(H).max() < 1e-9, H
        assert M == pytest.approx(P.M, abs=1e-10) and U == pytest.approx(P.U, rel=1e-12)
        if abs(P.tangent[-1]) > 0.3:
            h = 1e-4
            Up = correct_at(red, np.r_[P.x[:-1] + h * P.tangent[:-1] / P.tangent[-1], P.T + h], opts)[0].U
            Um = correct_at(red, np.r_[P.x[:-1] - h * P.tangent[:-1] / P.tangent[-1], P.T - h], opts)[0].U
            assert (Up - Um) / (2 * h) == pytest.approx(2.0 * P.M, abs=1e-6 * max(1.0, abs(P.M)))


@pytest.mark.parametrize("state", NEW)
@pytest.mark.parametrize("load", ["corner", "edge"])
def test_planar_states_classify_as_themselves_with_overlap(state, load):
    """Each planar state is named after itself; the 6-circle hexagrams record their
    two-layer arcs as contact: the outer 240 of each 600 degree edge doubled (state 1:
    80 % of the edges' length), the inner 120 of each 480 degree edge (state 2: 50 %), plus
    where the layers close in within a thickness next to the cusps (measured +0.02)."""
    m = quarter_model(state, load, 1.5)
    p = ReducedShooting(m, 8)
    sh = quarter_shape(p, p.planar_start(), 96)
    f = shape_features(sh, m.loops, m.ring.thickness)
    name, contact = classify_features(f)
    assert name == STATE_NAMES[state]
    assert f.turning_number == GEOMETRY[state][4]
    edge_share = 6.0 / (6.0 + 6.0 * m.ring.corner_length)
    if state == "six-circle-in":
        assert contact is True and abs(f.overlap - 0.8 * edge_share) < 0.03
    elif state == "six-circle-out":
        assert contact is True and abs(f.overlap - 0.5 * edge_share) < 0.03
    else:
        assert contact is False and f.overlap > 0.95       # six layers per lobe
    P, mask = loop_overlap(sh, m.ring.thickness)
    assert len(P) == len(mask) and mask.any()


def test_basic_states_have_no_overlap():
    """The star and the daisy never cross or double themselves; the 3-loop line and "8"
    (one loop of three) only where the "8"'s lobes kiss at the waist."""
    for st in ("star", "daisy", "line"):
        m = quarter_model(st, "corner", 0.5)
        p = ReducedShooting(m, 5)
        f = shape_features(quarter_shape(p, p.planar_start(), 64), m.loops, m.ring.thickness)
        assert f.overlap == 0.0, st


# ----------------------------------------------------------------------------- planar equilibria
def planar_energy(model, turns: int) -> float:
    """U L/GJ of the force-free planar equilibrium of `model`'s rod whose quarter turns by
    `turns` quarter turns: the moment is uniform, so every segment's curvature is its
    natural one plus one constant d, fixed by the turning; U = (a/2) (2 pi d)^2 x length.
    (The natural curvature of a corner is k0_corner - (k0_edge - kn_model), model.md.)"""
    nat = np.where(np.array(model.kinds) == "edge", model.kn_model,
                   model.k0 - (model.edge_k0 - model.kn_model))
    d = (turns / 4.0 - float(np.dot(model.xi, nat))) / model.length
    return 0.5 * model.a * (2.0 * math.pi * d) ** 2 * 4.0 * model.length * model.loops


def test_planar_energy_formula_is_the_models_own():
    for st in NEW + ("star", "daisy"):
        m = quarter_model(st, "corner", 1.37)
        assert planar_energy(m, m.quarter_turns) == pytest.approx(m.energy_initial, rel=1e-12)


# ----------------------------------------------------------------------------- the release
@pytest.fixture(scope="module")
def star_release():
    from hexatlas.engine.release import release_state
    return release_state("star", 1.5)


def test_star_at_kn_1_5_is_unstable_in_its_quarter_class(star_release):
    """The planar star far above its range has one negative eigenvalue of the free-free
    reduced Hessian; the discrete rods at 16 and 48 elements per edge agree to 1 %."""
    r = star_release
    assert not r.stable_initially
    assert r.eigenvalues[0] < -0.5 and r.eigenvalues[1] > 0          # one unstable mode
    assert r.min_eigenvalue_initial == pytest.approx(r.eigenvalues[0], rel=1e-2)


def test_star_release_lands_in_a_stable_six_circle_hexagram(star_release):
    """Let go along its unstable mode, the star relaxes into a planar 6-circle hexagram,
    stable, unloaded (M = 0), its energy at the requested tolerance, and equal to the
    analytic energy of the planar equilibrium of the star's rod that turns as that state
    (-5 quarter turns: state 2's shape, mirrored, with the star's corners)."""
    r = star_release
    assert r.status == "ok", r.message
    assert r.final_state == "6-circle-hexagram-out" and r.edge_contact is True
    assert r.final_min_eigenvalue > 0.1
    assert abs(r.final.M) < 1e-9
    assert r.features.planarity < 1e-9
    assert r.error_estimate <= r.tol * abs(r.energy_final)
    exact = planar_energy(r.model, -5)
    assert abs(r.energy_final - exact) <= r.tol * exact                  # measured 4.7e-9
    assert abs(r.energy_final - exact) <= 2.0 * r.error_estimate         # the estimate is honest
    assert r.energy_final < r.energy_initial / 40
    # what the model leaves out: on the way the contact-free rod runs into itself while it
    # is still far out of its plane (measured: 4e-6 L, against a thickness of 2.5e-3 L)
    s = r.summary()
    assert s["self_contact_en_route"] is True
    assert r.closest_approach_en_route < 0.1 * r.model.ring.thickness
    assert max(r.out_of_plane) > 0.2 and r.out_of_plane[0] == 0.0
    assert r.gaps[0] > 0.01                        # the planar star is far from touching itself


def test_star_release_the_other_way_is_the_mirror_image(star_release):
    """The two directions along the mode are mirror images through the ring's plane: the
    same state at the same energy."""
    from hexatlas.engine.release import release_state
    r = release_state("star", 1.5, mode_sign=-1.0, snapshots=False)
    assert r.final_state == star_release.final_state
    assert r.energy_final == pytest.approx(star_release.energy_final, rel=1e-10)


def test_state_one_exists_in_the_stars_rod_with_lower_energy():
    """Why the release's landing is a finding and not a given: state 1 (-7 quarter turns) is
    also a stable equilibrium of the star's rod at kn = 1.5, with the lower energy; the
    star's unstable mode in the quarter class simply leads elsewhere."""
    from hexatlas.engine.relax import DiscreteQuarter
    from hexatlas.engine.release import discrete_shape
    m = quarter_model("star", "corner", 1.5)
    dq = DiscreteQuarter(m, 24)
    k = np.repeat(quarter_model("six-circle-in", "corner", 1.5).k0, dq.per_segment)
    z = dq.pack(np.column_stack([k, np.zeros(dq.ne), np.zeros(dq.ne)]), 0.0, 0.0, True)
    rel = dq.relax(z, 0.0, True)
    assert rel.converged
    f = shape_features(discrete_shape(dq, rel.z), 1, m.ring.thickness)
    assert classify_features(f)[0] == "6-circle-hexagram-in"
    assert dq.reduced_hessian_eigenvalues(rel.z, 0.0, True)[0] > 0.1
    assert dq.energy(rel.z) == pytest.approx(planar_energy(m, -7), rel=1e-3)
    assert planar_energy(m, -7) < planar_energy(m, -5)


@pytest.mark.parametrize("state, kn", [("star", 0.5), ("six-circle-in", 1.5), ("six-circle-out", 1.5),
                                       ("six-loop-8", 1.5)])
def test_release_inside_the_range_stays_put(state, kn):
    from hexatlas.engine.release import release_state
    r = release_state(state, kn, snapshots=False)
    assert r.stable_initially and r.status == "ok"
    assert r.final_state == STATE_NAMES[state]
    assert r.energy_final == pytest.approx(r.energy_initial, rel=1e-12)
    assert r.relax_iterations == 0
    assert r.summary()["self_contact_en_route"] is None


def test_cli_release_writes_what_it_reports(tmp_path):
    """`hexatlas release` as a user calls it: the star at kn = 1.5 is released (exit 0),
    files written and read back; inside the range the star stays put; bad input is a usage
    error."""
    import json
    import pandas as pd
    from click.testing import CliRunner
    from hexatlas.cli import main
    out = tmp_path / "rel"
    res = CliRunner().invoke(main, ["release", "--state", "star", "--kn", "1.5", "--out", str(out)])
    assert res.exit_code == 0, res.output
    s = json.loads((out / "summary.json").read_text())
    assert s["stable_initially"] is False and s["lowest_eigenvalue"] < 0
    assert s["final_state"] == "6-circle-hexagram-out" and s["final_state"] in res.output
    assert s["energy_final"] < s["energy_initial"]
    fin = pd.read_csv(out / "shape_final.csv")
    assert {"x", "y", "z", "loop", "overlap"} <= set(fin.columns) and fin.overlap.any()
    assert (out / "release.png").stat().st_size > 10_000
    rel = pd.read_csv(out / "relaxation.csv")
    assert {"closest_approach", "out_of_plane"} <= set(rel.columns)
    assert rel.closest_approach.min() == pytest.approx(s["closest_approach_en_route"], rel=1e-9) \
        or rel.closest_approach.min() < s["closest_approach_en_route"]
    assert rel.energy.iloc[0] == pytest.approx(s["energy_initial"], rel=1e-6)
    assert np.all(np.diff(rel.energy.to_numpy()[1:]) <= 1e-9 * s["energy_initial"])   # descends
    res = CliRunner().invoke(main, ["release", "--state", "star", "--kn", "0.5", "--out", str(tmp_path / "s"),
                                    "--no-plot", "-q"])
    assert res.exit_code == 0
    s = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert s["stable_initially"] is True and s["final_state"] == "star-hexagram"
    res = CliRunner().invoke(main, ["release", "--state", "star", "--kn", "nan"])
    assert res.exit_code == 2 and "--kn" in res.output
    res = CliRunner().invoke(main, ["release", "--state", "circle", "--kn", "1"])
    assert res.exit_code == 2 and "--state" in res.output


# ----------------------------------------------------------------------------- transitions at 1.5
#: (state, load, left_sign) -> (final state, quarter turns of the final shape in the start's
#: model): the paper's inversion 1 -> 2 (and back) under corner and edge bend; the fold of
#: state 1 into the 6-loop "8" under corner+edge bend with the edges turned the other way;
#: state 2 under that load folds into the 3-loop "8"; the 6-loop "8" unfolds into the 3-loop "8"
TRANSITIONS = {("six-circle-in", "corner", 1.0): ("6-circle-hexagram-out", -5),
               ("six-circle-in", "edge", 1.0): ("6-circle-hexagram-out", -5),
               ("six-circle-out", "corner", 1.0): ("6-circle-hexagram-in", 7),
               ("six-circle-out", "edge", 1.0): ("6-circle-hexagram-in", 7),
               ("six-circle-in", "corner+edge", -1.0): ("6-loop-8", -9),
               ("six-circle-out", "corner+edge", -1.0): ("3-loop-8", 3),
               ("six-loop-8", "corner", 1.0): ("3-loop-8", 1)}
#: away from 1.5 (the sweep atlas_specs/six-circle.toml): state 1 folds into the 6-loop "8"
#: under plain corner bend, and the 6-loop "8" folds on into a 9-loop "8"
TRANSITIONS_AWAY = {("six-circle-in", "corner", 1.0, 1.8): ("6-loop-8", -9),
                    ("six-circle-in", "edge", 1.0, 1.8): ("6-loop-8", -9),
                    ("six-circle-out", "corner", 1.0, 1.1): ("3-loop-8", 3),
                    ("six-loop-8", "corner", 1.0, 2.5): ("9-loop-8", 5)}


@pytest.mark.parametrize("case", list(TRANSITIONS), ids=lambda c: f"{c[0]}-{c[1]}{'' if c[2] > 0 else '-neg'}")
def test_transitions_at_kn_1_5(case):
    """Each transition reaches T = pi and names its final state; the final energy is the
    analytic energy of the planar equilibrium of the start's rod turning as that state, and
    every estimated quantity meets the tolerance (the a-posteriori estimate)."""
    import hexatlas
    state, load, ls = case
    name, turns = TRANSITIONS[case]
    t = hexatlas.transition(state, load, 1.5, left_sign=ls)
    assert t.status == "ok", t.message
    assert t.final_state == name
    assert t.final_min_eigenvalue is None or t.final_min_eigenvalue > 0
    assert t.features.planarity < 1e-9
    assert t.energy_final == pytest.approx(planar_energy(t.model, turns), rel=2 * t.tol)
    err = t.relative_error()
    assert err is not None and err <= t.tol
    if load in ("corner", "edge") and state != "six-loop-8":
        assert t.barrier is not None and 3.0 < t.barrier < 3.7          # measured 3.34, 3.36
    assert_turning_rule(t, turns)


def assert_turning_rule(t, turns):
    """The final planar state's quarter turns (its body curvature k1 integrated along the
    quarter) are the expected ones, and obey the end-frame rule: at T = pi the section is
    turned over, so a planar final state turns by -quarter_turns (mod 4) quarter turns:
    a single bend changes the ring's turning number by 2 at most (7 -> 5 or 9; 5 -> 3 or 7)."""
    sh = t.shape(t.final, 64)
    # k1 is constant in each segment of a planar equilibrium (the node at a joint carries
    # the left segment's value: take each segment's last node)
    last = [int(np.flatnonzero(sh.seg == j)[-1]) for j in range(len(t.model.xi))]
    assert np.ptp(sh.k[sh.seg == 0, 0]) < 1e-9
    phi_q = 4.0 * float(np.dot(t.model.xi, sh.k[last, 0]))
    assert abs(phi_q - turns) < 1e-6, (phi_q, turns)
    assert (turns + t.model.quarter_turns) % 4 == 0


@pytest.mark.parametrize("case", list(TRANSITIONS_AWAY), ids=lambda c: f"{c[0]}-{c[1]}-{c[3]}")
def test_transitions_away_from_1_5(case):
    import hexatlas
    state, load, ls, kn = case
    name, turns = TRANSITIONS_AWAY[case]
    t = hexatlas.transition(state, load, kn, left_sign=ls)
    assert t.status == "ok", t.message
    assert t.final_state == name
    assert t.energy_final == pytest.approx(planar_energy(t.model, turns), rel=2 * t.tol)
    assert_turning_rule(t, turns)


# ----------------------------------------------------------------------------- stability ranges
def _quarter_lambda(state, kn):
    from hexatlas.engine.snaps import stability_eigenvalue
    p = ReducedShooting(quarter_model(state, "corner", kn), 8)
    return stability_eigenvalue(p, p.planar_start(), True)


def _bisect(f, a, b, tol=2e-4):
    fa = f(a)
    assert fa * f(b) < 0
    while b - a > tol:
        c = 0.5 * (a + b)
        if f(c) * fa > 0:
            a, fa = c, f(c)
        else:
            b = c
    return 0.5 * (a + b)


@pytest.mark.parametrize("state, brackets", [("six-circle-in", ((1.25, 1.35), (2.0, 2.1))),
                                             ("six-circle-out", ((0.9, 1.0), (1.7, 1.8)))])
def test_quarter_class_range_matches_whole_ring_stability(state, brackets):
    """Two independent methods: the quarter's free-free discrete rod (16 elements per edge,
    the release's test) and the whole ring's Bloch-class Jacobi problem (engine/stability.py,
    every class) give the same stability range of the 6-circle hexagrams, because their
    critical modes (Bloch classes 0 and 2) have the quarter's symmetry.  Measured: in
    (1.2958, 2.0657) vs (1.2968, 2.0642); out (0.9657, 1.7363) vs (0.9666, 1.7347): the
    quarter's discretization (1e-3 in kn at 16 elements per edge)."""
    from hexatlas.engine.stability import stable_range
    lo = _bisect(lambda k: _quarter_lambda(state, k), *brackets[0])
    hi = _bisect(lambda k: _quarter_lambda(state, k), *brackets[1])
    r = stable_range(state, step=0.05)
    assert {r.class_lower, r.class_upper} <= {0, 2}
    assert abs(lo - r.kn_lower) < 3e-3 and abs(hi - r.kn_upper) < 3e-3, (lo, hi, r)
    assert r.kn_lower < STRESS_FREE_KN[state] < r.kn_upper


@pytest.mark.parametrize("state", NEW + ("star", "daisy", "line"))
def test_overlap_sweep_matches_nearest_segment_gaps(state):
    """overlap_mask's sweep along the principal axis flags exactly the nodes whose nearest
    far segment (node_gaps, all pairs) is closer than the thickness: for the planar loop
    as built (in a plane x = const), turned to a generic orientation, and for thicknesses
    that cut through the two-layer arcs."""
    from hexatlas.engine.classify import node_gaps, overlap_mask
    m = quarter_model(state, "corner", 1.5 if state in NEW else 0.5)
    p = ReducedShooting(m, 6)
    P = loop_overlap(quarter_shape(p, p.planar_start(), 64), m.ring.thickness)[0]
    rng = np.random.default_rng(7)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    for pts in (P, P @ Q.T + rng.normal(size=3)):
        gaps, ds = node_gaps(pts)
        for t in (m.ring.thickness, 0.01, 0.05, 0.2):
            mask, ds2 = overlap_mask(pts, t)
            assert np.array_equal(mask, gaps < t)
            assert np.allclose(ds, ds2)
