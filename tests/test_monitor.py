"""Whole-ring stability per symmetry class along loaded paths (engine/monitor.py), checked
against the quarter's own Jacobian, the generic 13-equation sensitivities, the planar
whole-ring analysis of engine/stability.py, and itself at double resolution."""
import math

import numpy as np
import pytest

import hexatlas
from hexatlas.engine.bvp import ReducedShooting, shoot13
from hexatlas.engine.monitor import CLASSES, SymmetryMonitor, first_crossings, variational_shoot
from hexatlas.engine.stability import StabilityRing, stable_range
from hexatlas.engine.states import quarter_model
from hexatlas.engine.transition import continuation_options as options_for


def planar_monitor(state, kn, gripped_right, n=40):
    p = ReducedShooting(quarter_model(state, "corner", kn), n)
    return SymmetryMonitor(p, gripped_right=gripped_right), p.planar_start()


@pytest.fixture(scope="module")
def star_path():
    return hexatlas.transition("star", "edge", 0.25)


def test_variational_kernel_equals_generic_sensitivities(star_path):
    p = star_path.problem
    for P in star_path.connected.points[::6]:
        y0 = p.full_initial(P.x)
        S0 = np.random.default_rng(1).normal(size=(13, 9))
        S0[6:9] = 0.0                      # positions do not feed back
        S0[0:3, :6] = 0.0                  # dN only in the force columns (variational_start)
        y, S, _ = shoot13(y0, S0, *p.integration_args)
        w = variational_shoot(np.concatenate([y0[3:6], y0[9:13], S0.T.ravel()]), *p.integration_args)
        assert np.allclose(w[:7], np.r_[y[3:6], y[9:13]], rtol=0, atol=1e-13)
        assert np.allclose(w[7:].reshape(9, 13).T, S, rtol=0, atol=1e-11)


def test_symmetric_class_is_the_quarter_jacobian(star_path):
    """det D_symmetric / det J[:, :3] is one constant along the whole path (folds included)."""
    p = star_path.problem
    mon = SymmetryMonitor(p)
    ratios = []
    for P in star_path.connected.points:
        J = p.evaluate(P.x)[1]
        dJ = np.linalg.det(J[:, :3])
        if abs(dJ) > 1e-3:
            ratios.append(np.linalg.det(mon.matrices(P.x)["symmetric"]) / dJ)
    assert len(ratios) > 10 and np.ptp(ratios) < 1e-9 * abs(ratios[0])


@pytest.mark.parametrize("state", ["star", "daisy"])
def test_free_ring_classes_vanish_at_the_planar_limits(state):
    """Without the grips (B a free mirror point), the symmetric class's determinant of the
    planar state vanishes exactly at the stability limits engine/stability.py finds by its
    own transfer matrices (all four limits of star and daisy are D2-symmetric modes)."""
    rg = stable_range(state, StabilityRing())
    for kc in (rg.kn_lower, rg.kn_upper):
        vals = []
        for k in (kc - 1e-6, kc + 1e-6):
            mon, x = planar_monitor(state, k, gripped_right=False)
            vals.append(mon.determinants(x)["symmetric"])
        assert vals[0] * vals[1] < 0, (state, kc, vals)


@pytest.mark.parametrize("state, which", [("star", "kn_lower"), ("daisy", "kn_upper")])
def test_free_ring_odd_classes_hold_one_rigid_rotation_and_the_bloch_2_limit(state, which):
    """Free ring: each odd class holds exactly one rigid rotation (one zero singular value at
    every kn); at the star's lower and the daisy's upper limit (Bloch class 2, whose pair of
    modes splits into the symmetric and the odd-AB class) odd-AB drops a second one."""
    kc = getattr(stable_range(state, StabilityRing()), which)
    for cls in ("odd-A", "odd-B", "odd-AB"):
        for k in (kc - 0.01, kc, kc + 0.01):
            mon, x = planar_monitor(state, k, gripped_right=False)
            sv = np.linalg.svd(mon.matrices(x)[cls], compute_uv=False)
            assert sv[-1] < 1e-12 * sv[0]
            second = sv[-2] / sv[0]
            if cls == "odd-AB" and k == kc:
                assert second < 1e-10
            else:
                assert second > 1e-4


def test_gripped_planar_ring_is_regular_in_every_class():
    """With the grips, no rigid motion is left: every class determinant is nonzero at T = 0."""
    for state in ("star", "daisy", "line", "eight"):
        mon, x = planar_monitor(state, {"star": 1 / 3, "daisy": 2 / 3, "line": 0.2, "eight": 1.0}[state], True)
        for cls, d in mon.determinants(x).items():
            assert abs(d) > 1e-4, (state, cls, d)


def test_star_corner_near_its_lower_limit_breaks_symmetry():
    """Star under corner bend at kn = 0.03 (just above the limit 0.0272): the class odd about
    the mid-edge planes loses stability near 0.69 pi while the symmetric class is stable; the
    crossing converges with resolution, and the determinant changes sign there."""
    t = hexatlas.transition("star", "corner", 0.03)
    assert t.symmetry_breaking_class == "odd-A" and t.status == "ok"
    T = t.symmetry_breaking_theta
    assert 0.6 * math.pi < T < 0.8 * math.pi
    fine = hexatlas.transition("star", "corner", 0.03, tol=1e-11)
    assert abs(fine.symmetry_breaking_theta - T) < 1e-6
    s = t.summary()
    assert s["symmetry_breaking_theta"] == T and s["class_crossings"]["odd-A"] == T


def test_dip_between_saved_points_is_found():
    """At kn = 0.04 every saved point of the star's path has det odd-A > 0; the dip through
    zero lies between two of them and is found by the search around the local minimum."""
    t = hexatlas.transition("star", "corner", 0.04, monitor=False)
    mon = SymmetryMonitor(t.problem)
    assert all(mon.determinants(P.x)["odd-A"] > 0 for P in t.history[0].points)
    found = first_crossings(t.problem, t.history[0], options_for(t.tol))
    assert found["odd-A"] is not None and found["symmetric"] is None


@pytest.mark.parametrize("args", [("star", "corner", 1 / 3), ("daisy", "edge", 2 / 3), ("eight", "corner", 1.0)])
def test_stress_free_states_keep_their_symmetry(args):
    t = hexatlas.transition(*args)
    assert t.symmetry_breaking_theta is None
    extra = {"loops-odd-A"} if args[0] in ("line", "eight") else set()
    assert set(t.class_crossings) == set(CLASSES) | extra


def test_out_of_phase_pieces_of_the_3_loop_states():
    """3-loop states under independent grips: the out-of-phase even piece is the symmetric
    class's own problem (same matrix), the odd piece is its own class; at the stress-free
    line under corner bend it loses stability near 0.08 pi (a converged crossing) while the
    symmetric class stays stable."""
    t = hexatlas.transition("line", "corner", 0.0)
    mon = SymmetryMonitor(t.problem)
    assert mon.classes[-1] == "loops-odd-A"
    M = mon.matrices(t.connected.points[3].x)
    assert M["symmetric"].shape == (3, 3) and M["loops-odd-A"].shape == (3, 3)
    assert t.symmetry_breaking_class == "loops-odd-A" and t.class_crossings["symmetric"] is None
    assert 0.07 * math.pi < t.symmetry_breaking_theta < 0.09 * math.pi
    fine = hexatlas.transition("line", "corner", 0.0, tol=1e-11)
    assert abs(fine.symmetry_breaking_theta - t.symmetry_breaking_theta) < 1e-6
    # the one-loop states and a gripped free end have no out-of-phase class
    assert SymmetryMonitor(hexatlas.transition("star", "corner", 1 / 3, monitor=False).problem).classes == CLASSES
