"""Discretization error of the 8th-order shooting: observed order, and the engine's own
error estimate and tolerance against a fine reference (n = 16)."""
import math

import numpy as np
import pytest

from conftest import moment_events
from hexatlas.engine.bvp import ReducedShooting, steps_for_tolerance
from hexatlas.engine.continuation import continue_path
from hexatlas.engine.states import quarter_model
from hexatlas.engine.transition import transition

NS = (2, 3, 4, 6, 8)
N_REF = 16


def figures(n, opts):
    m = quarter_model("star", "corner", 1 / 3)
    p = ReducedShooting(m, n)
    raw = continue_path(p, p.planar_start(), opts)
    assert raw.status == "reached_end"
    mx, zero = moment_events(raw)
    return {"barrier": zero.U - raw.points[0].U, "moment_max": mx.M,
            "theta_moment_max": mx.T, "theta_moment_zero": zero.T}


@pytest.fixture(scope="module")
def refinement(opts):
    return {n: figures(n, opts) for n in NS + (N_REF,)}


def observed_order(refinement, key):
    ref = refinement[N_REF][key]
    err = np.array([abs(refinement[n][key] - ref) for n in NS])
    slope = np.polyfit(np.log(NS), np.log(err), 1)[0]
    return -slope, err


@pytest.mark.parametrize("key", ["barrier", "moment_max"])
def test_observed_order_is_about_eight(refinement, key):
    """Least-squares order over n = 2..8 against n = 16 (measured: barrier 6.8, M max 8.3:
    the half-length end segments get ceil(n/2) >= 2 steps, so n = 2, 3, 4 are not refined
    in proportion); the exact doubling n = 4 -> 8 gives 8.1 and 7.8."""
    order, err = observed_order(refinement, key)
    assert order > 6.0, (order, err)
    assert np.all(err > 0)
    # exact doubling of every segment's steps
    m = quarter_model("star", "corner", 1 / 3)
    s4, s8 = ReducedShooting(m, 4).nsteps, ReducedShooting(m, 8).nsteps
    assert np.all(s8 == 2 * s4)
    pair = math.log(err[NS.index(4)] / err[NS.index(8)]) / math.log(2.0)
    assert pair > 7.0, pair
    # the error at n = 8 is small but still above rounding, so the fit is meaningful
    assert err[-1] > 1e-12 and err[-1] < 1e-8


@pytest.mark.parametrize("tol", [1e-4, 1e-6, 1e-7, 1e-8, 1e-10])
def test_error_estimate_bounds_actual_error(refinement, tol):
    """Transition.error_estimates['barrier'] = |Q_n - Q_2n| is at least the actual error of
    the barrier against the n = 16 reference (actual <= 2 x estimate + 1e-13), and the
    reported figures meet the requested relative tolerance."""
    from hexatlas.engine.states import RESOLUTION_FACTOR
    t = transition("star", "corner", 1 / 3, tol=tol, snaps=False)
    # the a-priori resolution met the tolerance: no refinement
    assert t.refinements == 0 and t.n == math.ceil(steps_for_tolerance(tol) * RESOLUTION_FACTOR["star"])
    ref = refinement[N_REF]
    est = t.error_estimates["barrier"]
    actual = abs(t.barrier - ref["barrier"])
    assert actual <= 2.0 * est + 1e-13, (t.n, actual, est)
    for key in ("barrier", "moment_max"):
        got = {"barrier": t.barrier, "moment_max": t.summary()["moment_max"]}[key]
        assert abs(got - ref[key]) <= tol * abs(ref[key]), (key, t.n, got, ref[key])
    est_m = t.error_estimates["moment_max"]
    assert abs(t.summary()["moment_max"] - ref["moment_max"]) <= 2.0 * est_m + 1e-13


def test_steps_for_tolerance():
    assert [steps_for_tolerance(t) for t in (1e-4, 1e-6, 1e-7, 1e-8, 1e-10)] == [2, 3, 4, 5, 8]
    assert steps_for_tolerance(1e-14) > steps_for_tolerance(1e-10)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError):
            steps_for_tolerance(bad)
    with pytest.raises(ValueError):
        transition("star", "corner", 1 / 3, tol=-1.0)


def test_tolerance_is_met_beyond_the_calibration_case(opts):
    """transition(tol=...) promises the reported quantities to the relative tolerance tol.
    Checked on the "8" under edge bend at its stress-free kn = 1 against n = 32."""
    tol = 1e-8
    t = transition("eight", "edge", 1.0, tol=tol, snaps=False)
    m = quarter_model("eight", "edge", 1.0)
    p = ReducedShooting(m, 32)
    raw = continue_path(p, p.planar_start(), opts)
    mx, zero = moment_events(raw)
    s = t.summary()
    assert abs(s["barrier"] - (zero.U - raw.points[0].U)) <= tol * abs(zero.U)
    assert abs(s["moment_max"] - mx.M) <= tol * abs(mx.M), (s["moment_max"], mx.M)
