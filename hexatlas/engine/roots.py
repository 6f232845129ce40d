"""Brent's method for a root of a scalar function on a bracket (Brent, "Algorithms for
Minimization without Derivatives", 1973, ch. 4: bisection safeguarding the secant and
inverse quadratic interpolation).

The engine's own, where scipy.optimize.brentq would do the same: importing scipy.optimize
costs 0.15-0.35 s in every process that needs a root (the symmetry monitor's first class
crossing, the stability limits), on the critical path of an atlas run and of `hexatlas run`.
Same calling convention and convergence test as scipy's: stop when half the bracket is
below (xtol + rtol |x|) / 2 or f(x) == 0 (tests/test_roots.py compares the two).
"""
from __future__ import annotations

import math

__all__ = ["brentq", "RootError"]

EPS = 2.220446049250313e-16


class RootError(ValueError):
    """No sign change on the bracket, or no convergence in maxiter iterations."""


def brentq(f, a: float, b: float, xtol: float = 2e-12, rtol: float = 4 * EPS,
           maxiter: int = 100) -> float:
    """A root of f in [a, b], where f(a) and f(b) have opposite signs (or one is zero)."""
    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0:
        return b
    if (fa > 0) == (fb > 0):
        raise RootError(f"f(a) and f(b) must have opposite signs (f({a}) = {fa}, f({b}) = {fb})")
    c, fc = b, fb
    d = e = b - a
    for _ in range(maxiter):
        if (fb > 0) == (fc > 0):            # c: the bracket's other end
            c, fc = a, fa
            d = e = b - a
        if abs(fc) < abs(fb):               # b: the best estimate so far
            a, b, c = b, c, b
            fa, fb, fc = fb, fc, fb
        tol = 0.5 * (xtol + rtol * abs(b))
        m = 0.5 * (c - b)
        if abs(m) <= tol or fb == 0.0:
            return b
        if abs(e) >= tol and abs(fa) > abs(fb):
            s = fb / fa
            if a == c:                      # secant
                p, q = 2.0 * m * s, 1.0 - s
            else:                           # inverse quadratic interpolation
                q, r = fa / fc, fb / fc
                p = s * (2.0 * m * q * (q - r) - (b - a) * (r - 1.0))
                q = (q - 1.0) * (r - 1.0) * (s - 1.0)
            if p > 0:
                q = -q
            else:
                p = -p
            if 2.0 * p < min(3.0 * m * q - abs(tol * q), abs(e * q)):
                e, d = d, p / q             # the interpolation is accepted
            else:
                d = e = m                   # bisection
        else:
            d = e = m
        a, fa = b, fb
        b += d if abs(d) > tol else math.copysign(tol, m)
        fb = f(b)
    raise RootError(f"no convergence in {maxiter} iterations (bracket [{b}, {c}])")
