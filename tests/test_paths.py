"""Whole paths against the independent reference and the paper's single cases."""
import math

import numpy as np
import pytest

from conftest import REFERENCE_FIGURES, REFERENCE_ROUNDING, assert_close, moment_events
from hexatlas.engine.continuation import correct_at

PI = math.pi


def solve_at_thetas(t, thetas, opts):
    """Fine local solves at the given T: guesses interpolated along the connected path
    (monotone in T for these cases), then Newton at fixed T."""
    X = t.connected.x
    T = X[:, -1]
    assert np.all(np.diff(T) > 0), "the connected path is expected to be monotone in T"
    out = []
    for th in thetas:
        g = np.array([np.interp(th, T, X[:, i]) for i in range(X.shape[1])])
        g[-1] = th
        P, _ = correct_at(t.problem, g, opts)
        assert P.T == th
        out.append(P)
    return out


@pytest.fixture(scope="module")
def engine_at_reference(star_corner, reference, opts):
    return solve_at_thetas(star_corner, reference.theta.to_numpy(), opts)


def test_reference_path_moment(engine_at_reference, reference):
    """M(T) of the star, corner bend, kn = 1/3 against the independent solver at all of its
    points: within 1e-6 of the path's moment scale (max |M| = 3.4966).  Measured: the largest
    deviation is 1.15e-6 (3.3e-7 of the scale), smooth in T: the reference's own RK4 error;
    the engine's n = 5 moment is within 4e-8 of its n = 16 one."""
    M = np.array([P.M for P in engine_at_reference])
    Mref = reference.moment.to_numpy()
    scale = np.abs(Mref).max()
    assert_close(M, Mref, atol=1e-6 * scale, what="M vs reference")
    # and relative 1e-6 where the moment is of the order of its scale
    big = np.abs(Mref) > 0.5 * scale
    assert_close(M[big], Mref[big], rtol=1e-6, what="M vs reference (|M| > scale/2)")


def test_reference_path_energy(engine_at_reference, reference):
    """U(T) against the reference: 1e-6 relative (floor 1e-6 absolute where U ~ 0).
    Measured: max |dU| = 1.0e-7 (1e-8 relative)."""
    U = np.array([P.U for P in engine_at_reference])
    Uref = reference.energy.to_numpy()
    assert_close(U, Uref, rtol=1e-6, atol=1e-6, what="U vs reference")


def test_reference_derived_figures(star_corner):
    """M max, its T, T of M = 0, barrier and U(pi) against the README's figures.  Those are
    printed to 5 decimals, so they are compared to half a unit of the last digit plus 1e-6
    relative (the engine's figures are good to ~1e-9, see test_convergence.py)."""
    s = star_corner.summary()
    got = {"moment_max": s["moment_max"], "theta_moment_max": s["theta_moment_max"],
           "theta_moment_zero": s["theta_moment_zero"], "barrier": s["barrier"],
           "energy_pi": star_corner.connected.points[-1].U}
    assert star_corner.connected.points[-1].T == PI
    for k, ref in REFERENCE_FIGURES.items():
        unit = PI if k.startswith("theta") else 1.0
        assert abs(got[k] - ref) / unit <= REFERENCE_ROUNDING + 1e-6 * abs(ref / unit), (k, got[k], ref)
    assert s["energy_final"] == pytest.approx(REFERENCE_FIGURES["energy_pi"], abs=REFERENCE_ROUNDING)


def test_event_points_are_what_they_claim(star_corner, opts):
    """The moment maximum has dM/dT = 0 (checked by local solves at T +- 1e-4); the M = 0
    event has M = 0; the barrier is U there minus U(0)."""
    mx, zero = moment_events(star_corner.connected)
    p = star_corner.problem
    Ms = []
    for dT in (-1e-4, 0.0, 1e-4):
        g = mx.x + dT * mx.tangent / mx.tangent[-1]
        g[-1] = mx.T + dT
        Ms.append(correct_at(p, g, opts)[0].M)
    assert Ms[1] >= max(Ms[0], Ms[2])
    assert abs(Ms[2] - Ms[0]) / 2e-4 < 1e-6          # dM/dT at the maximum
    assert abs(zero.M) < 1e-10
    # the path's own barrier (resolution n) and the reported one (re-solved at 2n) differ
    # by the barrier's error estimate, which is within tol of the barrier
    own = zero.U - star_corner.connected.points[0].U
    est = star_corner.error_estimates["barrier"]
    assert abs(star_corner.barrier - own) == pytest.approx(est, rel=1e-6, abs=1e-14)
    assert est <= star_corner.tol * abs(zero.U)


@pytest.mark.parametrize("path", [("star", "edge", 0.25), ("line", "corner", 0.3),
                                  ("daisy", "corner", 2 / 3)])
def test_stationary_events_equal_brent_along_the_step(path, opts):
    """Folds and maxima of M, located by Hermite trials and secants, are the zeros of the
    slope (dT/ds, dM/ds) that Brent's method finds on the same step from the same two path
    points: the same T to 1e-10, and the slope below event_tol there."""
    from scipy.optimize import brentq
    from hexatlas.engine.continuation import CountingProblem, point_on_step
    from hexatlas.engine.transition import transition
    t = transition(*path, tol=1e-6, monitor=False, snaps=False)
    slope = {"fold": lambda P: float(P.tangent[-1]), "moment_max": lambda P: float(P.dM @ P.tangent)}
    found = [e for e in t.connected.events if e.kind in slope]
    assert found
    f = CountingProblem(t.problem)
    for e in found:
        A, B = t.connected.points[e.index - 1], t.connected.points[e.index]
        h = float(A.tangent @ (B.x - A.x))
        g = lambda s: slope[e.kind](point_on_step(f, A, s, opts))  # noqa: E731
        s = brentq(g, 0.0, h, xtol=1e-14, rtol=1e-14)
        assert abs(point_on_step(f, A, s, opts).T - e.point.T) < 1e-10, e.kind
        assert abs(slope[e.kind](e.point)) < opts.event_tol


@pytest.mark.parametrize("path", [("star", "corner", 0.45), ("line", "corner", 0.3),
                                  ("daisy", "edge", 0.9)])
def test_reported_events_are_those_of_the_path_at_double_resolution(path, opts):
    """The reported barrier, M max and T of M = 0 are the error estimate's re-solves at
    resolution 2n: they equal the events of a path continued at 2n (located by the
    continuation, an independent route), and lie closer to a converged reference (n = 32)
    than the path's own values at n: 2^-8 of their error where n is in the asymptotic
    range, at least a quarter of it at the coarsest n (3, M max of the daisy: 0.19)."""
    from hexatlas.engine.bvp import ReducedShooting
    from hexatlas.engine.continuation import continue_path
    from hexatlas.engine.result import Transition
    from hexatlas.engine.transition import transition
    t = transition(*path, tol=1e-4)
    s = t.summary()

    def events(n):
        prob = ReducedShooting(t.model, n)
        ref = Transition(model=t.model, tol=0.0, n=n, problem=prob,
                         connected=continue_path(prob, prob.planar_start(), opts))
        mx, zero = ref.moment_events()
        return {"barrier": ref.barrier, "moment_max": mx.point.M, "theta_moment_zero": zero.point.T}

    fine, converged = events(2 * t.n), events(32)
    mx, zero = t.moment_events()
    own = {"barrier": zero.point.U - t.energy_initial, "moment_max": mx.point.M,
           "theta_moment_zero": zero.point.T}
    for k in fine:
        assert s[k] == pytest.approx(fine[k], rel=1e-9), k
        assert abs(s[k] - converged[k]) < 0.25 * abs(own[k] - converged[k]), k


def test_star_corner_kn_045_inverts_to_daisy(get_transition):
    t = get_transition("star", "corner", 0.45)
    s = t.summary()
    assert s["status"] == "ok" and s["reached_pi"]
    assert s["final_state"] == "daisy-hexagram"
    assert 0.45 * PI < s["theta_moment_zero"] < 0.56 * PI, s["theta_moment_zero"] / PI
    assert 3.0 < s["barrier"] < 6.0, s["barrier"]         # paper: ~4 (measured 4.91)
    assert s["folds"] == []


def test_star_edge_kn_020_folds_to_line(get_transition):
    t = get_transition("star", "edge", 0.20)
    s = t.summary()
    assert s["final_state"] == "3-loop-line"
    assert 0.40 * PI < s["theta_moment_zero"] < 0.50 * PI, s["theta_moment_zero"] / PI
    assert 3.5 < s["barrier"] < 5.0, s["barrier"]
    assert s["folds"] == []


def test_star_edge_kn_025_has_a_fold_and_ends_as_line(get_transition):
    """T increases, decreases and increases again; the ring snaps near 0.6 pi and ends as
    the 3-loop line."""
    t = get_transition("star", "edge", 0.25)
    s = t.summary()
    assert len(s["folds"]) >= 1
    assert s["final_state"] == "3-loop-line"
    assert s["snaps"] >= 1
    assert 0.55 * PI < s["snap_thetas"][0] < 0.68 * PI, s["snap_thetas"][0] / PI
    T = np.array([P.T for P in t.connected.points])
    dT = np.sign(np.diff(T))
    assert dT[0] > 0 and (dT < 0).any() and dT[-1] > 0


def test_star_edge_kn_one_third_inverts_to_daisy(get_transition):
    s = get_transition("star", "edge", 1 / 3).summary()
    assert s["final_state"] == "daisy-hexagram"
    assert 9.0 < s["barrier"] < 13.0, s["barrier"]          # paper: ~11 (measured 10.30)


def test_star_corner_kn_one_third_folds_into_line(star_corner):
    s = star_corner.summary()
    assert s["final_state"] == "3-loop-line"
    assert s["folds"] == []
    T = np.array([P.T for P in star_corner.connected.points])
    assert np.all(np.diff(T) > 0)                           # T increases monotonically


@pytest.mark.parametrize("case", [("star", "corner", 1 / 3), ("star", "corner", 0.45),
                                  ("star", "edge", 0.20), ("star", "edge", 0.25),
                                  ("star", "edge", 1 / 3)])
def test_moment_vanishes_at_pi(get_transition, case):
    """Paths that reach T = pi arrive there unloaded: M(pi) = 0 to solver tolerance."""
    t = get_transition(*case)
    assert t.reached_pi
    end = t.connected.points[-1]
    assert end.T == PI
    assert abs(end.M) < 1e-9, end.M
    assert not t.released                 # no release was needed
    assert abs(t.final.M) < 1e-9


@pytest.mark.parametrize("case", [("star", "corner", 1 / 3), ("star", "edge", 0.25)])
def test_energy_derivative_is_twice_the_moment(get_transition, opts, case):
    """dU/dT = 2 M (two loaded points, each turned by T): central differences of local
    solves at T +- h and T +- h/2 along the connected path (Richardson, fourth order),
    1e-6 relative to the moment scale.  Points where the path is nearly vertical in T
    (|dT/ds| < 0.1, next to a fold) are skipped: T is a poor parameter there.
    Measured: 1.0e-8 (corner 1/3) and 5.6e-8 (edge 0.25), the n = 5 discretization."""
    t = get_transition(*case)
    p = t.problem
    scale = max(abs(P.M) for P in t.connected.points)
    worst, checked = 0.0, 0

    def U_at(P, dT):
        g = P.x + dT * P.tangent / P.tangent[-1]
        g[-1] = P.T + dT
        Q = correct_at(p, g, opts)[0]
        assert np.abs(Q.x - P.x).max() < 50 * abs(dT)        # stayed on this branch
        return Q.U

    for P in t.connected.points[1:-1]:
        if abs(P.tangent[-1]) < 0.1:
            continue
        h = 1e-4 * min(1.0, abs(P.tangent[-1]) / 0.5) ** 2
        D1 = (U_at(P, h) - U_at(P, -h)) / (2 * h)
        D2 = (U_at(P, h / 2) - U_at(P, -h / 2)) / h
        dUdT = (4 * D2 - D1) / 3
        worst = max(worst, abs(dUdT - 2.0 * P.M) / (2.0 * scale))
        checked += 1
    assert checked >= 10
    assert worst < 1e-6, worst
