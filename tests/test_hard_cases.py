"""Hard cases of the atlas: folds, snaps to another branch, stability limits, releases."""
from __future__ import annotations

import math

import numpy as np
import pytest

from hexatlas.engine.classify import classify_features, shape_features
from hexatlas.engine.shapes import quarter_shape
from hexatlas.engine.transition import transition


@pytest.fixture(scope="module")
def star_edge_025():
    return transition("star", "edge", 0.25)


def test_star_edge_025_fold_same_final_state(star_edge_025):
    """T increases, decreases and increases again (two folds): the ring snaps at the
    first fold (near 0.6 pi) onto the part of the same connected path beyond the second
    fold, and ends as the 3-loop line either way."""
    t = star_edge_025
    assert t.reached_pi and len(t.folds) == 2
    assert 0.55 * math.pi < t.folds[0] < 0.65 * math.pi and t.folds[1] < t.folds[0]
    assert len(t.snaps) == 1 and t.snaps[0].theta_from == pytest.approx(t.folds[0], abs=1e-12)
    L = t.snaps[0]
    assert L.energy_to < L.energy_from and L.min_eigenvalue > 0
    assert t.final_state == "3-loop-line"
    end = t.connected.points[-1]
    f = shape_features(quarter_shape(t.problem, end.x), t.model.loops, t.model.ring.thickness)
    assert classify_features(f)[0] == "3-loop-line"          # the connected path agrees
    assert t.branch_check["ok"], t.branch_check
    # the landing lies on the connected path's last part: same energy at the same T
    second = [e for e in t.connected.events if e.kind == "fold"][1].point
    last = [P for P in t.connected.points if P.arclength > second.arclength]
    Ts = np.array([P.T for P in last]); Us = np.array([P.U for P in last])
    assert np.interp(L.theta_to, Ts, Us) == pytest.approx(L.energy_to, rel=1e-3)


def test_star_corner_above_07_snaps_to_another_branch():
    """Above ~0.69 the connected path folds back to T = 0 (a loaded, non-planar star):
    under increasing T the ring snaps at the fold and inverts into the daisy."""
    t = transition("star", "corner", 0.72)
    assert t.connected.status == "returned" and not t.reached_pi
    assert len(t.snaps) == 1
    L = t.snaps[0]
    assert 0.25 * math.pi < L.theta_from < 0.33 * math.pi
    assert L.energy_to < L.energy_from - 1.0 and L.min_eigenvalue > 0
    assert t.final_state == "daisy-hexagram" and abs(t.final.M) < 1e-8
    assert t.branch_check["ok"], t.branch_check
    s = t.summary()
    assert s["snaps"] == 1 and s["path_end"] == "returned" and s["barrier"] > 0


@pytest.mark.parametrize("state, load, kn, final, snaps", [
    ("star", "corner", 0.03, "3-loop-line", 0),
    ("star", "corner", 0.78, "daisy-hexagram", 1),
    ("daisy", "corner", 0.32, "star-hexagram", 1),
    ("eight", "edge", 0.64, "3-loop-line", 1),
])
def test_stability_limits(state, load, kn, final, snaps):
    t = transition(state, load, kn)
    assert t.status == "ok", t.message
    assert t.final_state == final and len(t.snaps) == snaps
    if snaps:
        assert t.branch_check["ok"], t.branch_check


def test_star_corner_078_folds_near_quarter_pi():
    """Paper: at the upper stability limit the rod model snaps at T ~ pi/4 and the
    continuation returns to T = 0."""
    t = transition("star", "corner", 0.78, snaps=False)
    assert t.connected.status == "returned"
    assert t.folds[0] == pytest.approx(math.pi / 4, abs=0.1 * math.pi)


def test_snap_machinery_changes_nothing_without_folds():
    a = transition("star", "corner", 1 / 3, snaps=True)
    b = transition("star", "corner", 1 / 3, snaps=False)
    assert not a.folds and not a.snaps and not a.released
    assert a.history[0] is a.connected
    assert a.final_state == b.final_state == "3-loop-line"
    assert a.energy_final == b.energy_final and a.barrier == b.barrier


@pytest.mark.parametrize("load", ["corner", "edge"])
def test_stress_free_line_folds_into_8_with_edge_contact(load):
    """Paper: for the stress-free 3-loop line the edges of the 3-loop 8 contact in the middle."""
    t = transition("line", load, 0.0)
    assert t.final_state == "3-loop-8" and t.edge_contact is True
    assert t.features.lobe_gap < t.model.ring.thickness


def test_line_contact_depends_on_the_sign_of_kn():
    pos, neg = transition("line", "corner", 0.3), transition("line", "corner", -0.3)
    assert pos.final_state == neg.final_state == "3-loop-8"
    assert pos.edge_contact is True and neg.edge_contact is False
    assert neg.features.lobe_gap > 2 * neg.model.ring.thickness
    # the two 8s store the same energy (U ~ (c - kn)^2 with c -> -c, kn -> -kn)
    assert pos.energy_final == pytest.approx(neg.energy_final, rel=1e-8)


def test_release_of_a_loaded_ring_falls_into_the_unloaded_state():
    """Released at T = 0.92 pi (M < 0 there, past the saddle), the stress-free star under
    corner bend turns on by itself into the 3-loop line at T = pi (M = 0)."""
    from hexatlas.engine.continuation import correct_at
    from hexatlas.engine.relax import DiscreteQuarter
    from hexatlas.engine.snaps import release, stability_eigenvalue
    t = transition("star", "corner", 1 / 3)
    pts = t.connected.points
    i = next(i for i, P in enumerate(pts) if P.T > 0.92 * math.pi)
    A, B = pts[i - 1], pts[i]
    w = (0.92 * math.pi - A.T) / (B.T - A.T)
    start, _ = correct_at(t.problem, A.x + w * (B.x - A.x))
    assert start.M < -0.5
    end, lam, iters = release(t.problem, DiscreteQuarter(t.model, 48), start)
    assert abs(end.M) < 1e-9 and lam > 0
    assert end.T == pytest.approx(math.pi, abs=1e-6)
    assert end.U == pytest.approx(t.energy_final, rel=1e-8)
    assert stability_eigenvalue(t.problem, end.x, free_T=True) > 0


@pytest.mark.parametrize("tol", [1e-11, 1e-12])
def test_tight_tolerance_with_a_corner_at_the_free_end(tol):
    """Edge bend puts a corner (k1 ~ 32) at the free end: Newton's stopping test is relative
    to the unknowns' size, so a tight tolerance still converges."""
    t = transition("line", "edge", 0.0, tol=tol)
    assert t.status == "ok", t.message
    assert t.final_state == "3-loop-8" and t.relative_error() <= tol


@pytest.mark.parametrize("state,load,kn,free_T", [("star", "edge", 0.25, False), ("star", "edge", 0.25, True),
                                                  ("daisy", "corner", 0.36, False), ("line", "corner", 0.5, False),
                                                  ("star", "corner+edge", 0.5, False),
                                                  ("star", "corner+edge", 0.5, True)])
def test_discrete_rod_hessian_matches_finite_differences(state, load, kn, free_T):
    """The stability test's Hessian of E - lam . C, assembled from the rotation chain's
    structure, equals the central differences of the exact gradient (to their own error,
    ~1e-10), with the global angle free or tied to T and with T free: at a snap's landing
    or mid-path, projected onto the constraint."""
    from hexatlas.engine.relax import (DiscreteQuarter, constraint, energy_grad, lagrangian_hessian,
                                       lagrangian_hessian_fd, project_onto, sample_elements)
    t = transition(state, load, kn, tol=1e-6, monitor=False)
    pt = t.snaps[0].point if t.snaps else t.connected.points[len(t.connected.points) // 2]
    p, x = t.problem, pt.x
    dq = DiscreteQuarter(p.model, 16, p.left_sign)
    z = dq.pack(sample_elements(p, dq, x), x[2], x[-1], free_T)
    nz, Ti, gi, gs = dq.layout(free_T)
    project_onto(z, dq.metric_inverse(free_T), dq.lens, Ti, x[-1], gi, 0.0, gs, 1e-13, dq.turns)
    m = dq.model
    grad = np.empty(nz)
    energy_grad(z, dq.lens, dq.k0e, m.a, m.b, m.Mn, grad)
    A = constraint(z, dq.lens, Ti, x[-1], gi, 0.0, gs, True, dq.turns)[1]
    lam = np.linalg.lstsq(A.T, grad, rcond=None)[0]
    assert np.abs(lam).max() > 1e-3                     # a loaded state: the chain terms count
    args = (z, lam, dq.lens, dq.k0e, m.a, m.b, m.Mn, Ti, x[-1], gi, 0.0, gs, 1e-6, dq.turns)
    H, H_fd = lagrangian_hessian(*args), lagrangian_hessian_fd(*args)
    scale = np.abs(H_fd).max()
    assert np.abs(H - H_fd).max() < 1e-8 * scale
    assert np.abs(H - H.T).max() < 1e-9 * scale


@pytest.mark.parametrize("free_T", [False, True])
def test_tangent_block_eigenvalues_equal_the_projected_modes(free_T):
    """The reduced Hessian's eigenvalues from the Householder tangent block (O(n^2)) equal
    those of reduced_hessian_modes (projector and lifted constraint directions, a
    different construction) and of the explicit null-space basis Z^T H Z."""
    from hexatlas.engine.relax import DiscreteQuarter, project_onto, sample_elements, tangent_block
    from hexatlas.engine.snaps import STABILITY_RESOLUTION
    t = transition("star", "edge", 0.25, tol=1e-5, monitor=False)
    problem, x = t.problem, t.snaps[0].point.x
    dq = DiscreteQuarter(problem.model, STABILITY_RESOLUTION, problem.left_sign)
    z = dq.pack(sample_elements(problem, dq, x), x[2], x[-1], free_T)
    nz, Ti, gi, gs = dq.layout(free_T)
    project_onto(z, dq.metric_inverse(free_T), dq.lens, Ti, x[-1], gi, 0.0, gs, 1e-13, dq.turns)
    Hs, As, _ = dq._metric_hessian(z, x[-1], free_T, 1e-6)
    Z = np.linalg.qr(As.T, mode="complete")[0][:, As.shape[0]:]
    K = tangent_block(Hs, As)
    assert K.shape == (nz - 3, nz - 3) and np.array_equal(K, K.T)
    ev = np.linalg.eigvalsh(K)
    scale = np.abs(ev).max()
    assert np.abs(ev - np.linalg.eigvalsh(Z.T @ Hs @ Z)).max() < 1e-12 * scale
    modes = dq.reduced_hessian_modes(z, x[-1], free_T)[0]
    assert np.abs(ev - modes).max() < 1e-9 * scale
    lam = dq.reduced_hessian_eigenvalues(z, x[-1], free_T, count=1)
    assert lam[0] == pytest.approx(ev[0], abs=1e-12 * scale)
    assert (lam[0] > 0) == (not free_T)     # the landing: stable at fixed T, not with T free
