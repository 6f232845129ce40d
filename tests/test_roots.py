"""The engine's Brent root finder against scipy.optimize.brentq (same convention, same
convergence test) and against known roots."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq as scipy_brentq

from hexatlas.engine.roots import RootError, brentq

CASES = [
    (lambda x: x * x - 2.0, 0.0, 2.0, math.sqrt(2.0)),
    (lambda x: math.cos(x) - x, 0.0, 1.0, 0.7390851332151607),
    (lambda x: (x - 1.0) ** 3, 0.0, 3.0, 1.0),                   # a triple root
    (lambda x: math.exp(x) - 1e6, 0.0, 20.0, math.log(1e6)),
    (lambda x: math.tanh(50.0 * (x - 0.3)), -1.0, 1.0, 0.3),     # a steep step
    (lambda x: x ** 9, -1.0, 4.0, 0.0),
    (lambda x: 1.0 if x < 0.123456789 else -1.0, 0.0, 1.0, 0.123456789),  # a jump
]


@pytest.mark.parametrize("f, a, b, root", CASES)
@pytest.mark.parametrize("xtol", [1e-6, 1e-9, 1e-12])
def test_brentq_finds_the_root_as_scipy_does(f, a, b, root, xtol):
    ours = brentq(f, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
    ref = scipy_brentq(f, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps, maxiter=200)
    scale = xtol + 4 * np.finfo(float).eps * abs(root)
    if root == 0.0:                      # x^9: flat, |f| < tiny well before x = 0
        assert abs(ours) < 1e-2 and abs(f(ours)) < 1e-18
    else:
        assert abs(ours - root) <= 2 * scale
    assert abs(ours - ref) <= 2 * scale + (1e-2 if root == 0.0 else 0.0)


def test_brentq_takes_few_evaluations_on_a_smooth_root():
    calls = []

    def f(x):
        calls.append(x)
        return math.cos(x) - x
    brentq(f, 0.0, 1.0, xtol=1e-14)
    assert len(calls) <= 10


def test_brentq_ends_of_the_bracket_and_errors():
    assert brentq(lambda x: x, 0.0, 1.0) == 0.0
    assert brentq(lambda x: x - 1.0, 0.0, 1.0) == 1.0
    with pytest.raises(RootError, match="opposite signs"):
        brentq(lambda x: x * x + 1.0, -1.0, 1.0)
    with pytest.raises(RootError, match="no convergence"):
        brentq(lambda x: math.cos(x) - x, 0.0, 1.0, xtol=1e-300, rtol=0.0, maxiter=3)
