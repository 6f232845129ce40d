"""Floats to text as Python's "%.12g" writes them, compiled: the shape files' ~3000 values
per point cost ~0.3 us each through the % operator, about a tenth of a point's CPU.

For a value x, %.12g writes D = x * 10^(11 - e) rounded to an integer half-even (e the
decimal exponent of x after rounding, so that 10^11 <= D < 10^12), in fixed notation when
-4 <= e < 12, else as d.ddde+XX, trailing zeros dropped.  Python rounds the exact binary
value.  Here the product x * 10^p is formed as a double plus an error term: exactly for
p <= 22 (|x| >= 1e-11; Dekker's two-product by the exact double 10^p), which decides the
rounding exactly, ties included; for smaller |x| (the out-of-plane coordinates of a planar
ring, ~1e-17) to ~1e-31 relative, which decides it unless the scaled value lies on a
rounding boundary.  The values the kernel cannot decide (that case, |x| outside
LOW..HIGH, non-finite) are left to Python: the kernel marks their place and `format_rows`
fills it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["format_rows"]

_POW10 = np.array([10.0 ** k for k in range(23)])
#: the ASCII digits of 00, 01, ..., 99
_PAIRS = np.frombuffer("".join("%02d" % i for i in range(100)).encode(), dtype=np.uint8).copy()
_SPLIT = 134217729.0                         # 2^27 + 1
#: the byte the kernel writes where Python formats the value
_HOLE = 0


@njit(cache=True, inline="always")
def _two_product(a, b):
    """(p, err) with p = fl(a b) and p + err = a b exactly (Dekker, no FMA needed)."""
    p = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    err = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, err


#: the values the kernel writes: LOW <= |x| < HIGH; others, the non-finite ones and the
#: few it cannot round with certainty (below) are Python's
LOW, HIGH = 1e-280, 1e12


@njit(cache=True)
def _scaled(ax, p):
    """(hi, lo, exact): ax * 10^p as hi + lo.  Exact for p <= 22 (one two-product by the
    exact double 10^p); beyond, one product by 10^22 (or less) per step, each step's
    rounding left in lo: relative error ~1e-31, far below the 1e-12 the rounding needs."""
    if p <= 22:
        hi, lo = _two_product(ax, _POW10[p])
        return hi, lo, True
    hi, lo = ax, 0.0
    rem = p
    while rem > 0:
        k = min(rem, 22)
        ph, pl = _two_product(hi, _POW10[k])
        pl += lo * _POW10[k]
        hi = ph + pl                            # renormalised (fast two-sum)
        lo = pl - (hi - ph)
        rem -= k
    return hi, lo, False


@njit(cache=True)
def _digits12(ax):
    """(D, e, ok) with D = round_half_even(ax * 10^(11 - e)) in [1e11, 1e12) and e the
    decimal exponent after rounding, for LOW <= ax < HIGH.  ok False: the scaled value
    lies too near a rounding boundary for an inexact product to decide (Python's)."""
    p = max(11 - int(math.floor(math.log10(ax))), 0)
    hi, lo, exact = 0.0, 0.0, True
    for _ in range(4):                          # log10 may be off by one at a power of ten
        hi, lo, exact = _scaled(ax, p)
        if hi < 1e11 or (hi == 1e11 and lo < 0.0):
            p += 1
            continue
        if (hi > 1e12 or (hi == 1e12 and lo >= 0.0)) and p > 0:
            p -= 1
            continue
        break
    f = math.floor(hi)
    r = hi - f                                  # exact: hi < 2^40
    # inexact: lo's sign decides a boundary case only where lo exceeds the product's error
    # (a few 2^-106 of hi per step; 1e-29 of hi leaves a wide margin)
    if not exact and (r == 0.5 or hi == 1e11 or hi == 1e12) and abs(lo) <= 1e-29 * hi:
        return np.int64(-1), 0, False
    e = 11 - p
    D = np.int64(f)
    if r > 0.5 or (r == 0.5 and (lo > 0.0 or (lo == 0.0 and D % 2 == 1))):
        D += 1
    if D >= 1000000000000:                      # rounded up to the next power of ten
        D //= 10
        e += 1
    return D, e, True


@njit(cache=True)
def _put_float(buf, k, x, dig):
    """Write x as %.12g into buf at k (dig: room for 12 digits), or a hole byte where the
    value is Python's to format; returns (the new k, whether x was written)."""
    if x == 0.0:
        if math.copysign(1.0, x) < 0:
            buf[k] = 45                         # '-'
            k += 1
        buf[k] = 48
        return k + 1, True
    ax = abs(x)
    D, e, ok = (np.int64(-1), 0, False) if not LOW <= ax < HIGH else _digits12(ax)
    if not ok:                                  # nan too
        buf[k] = _HOLE
        return k + 1, False
    if x < 0:
        buf[k] = 45
        k += 1
    for i in range(10, -1, -2):                # two digits per division
        two = D % 100
        D //= 100
        dig[i] = _PAIRS[2 * two]
        dig[i + 1] = _PAIRS[2 * two + 1]
    nd = 12
    while nd > 1 and dig[nd - 1] == 48:         # trailing zeros dropped
        nd -= 1
    if -4 <= e < 12:
        if e >= 0:
            for i in range(e + 1):
                buf[k] = dig[i] if i < nd else 48
                k += 1
            if nd > e + 1:
                buf[k] = 46                     # '.'
                k += 1
                for i in range(e + 1, nd):
                    buf[k] = dig[i]
                    k += 1
        else:
            buf[k] = 48
            buf[k + 1] = 46
            k += 2
            for _ in range(-e - 1):
                buf[k] = 48
                k += 1
            for i in range(nd):
                buf[k] = dig[i]
                k += 1
    else:
        buf[k] = dig[0]
        k += 1
        if nd > 1:
            buf[k] = 46
            k += 1
            for i in range(1, nd):
                buf[k] = dig[i]
                k += 1
        buf[k] = 101                            # 'e'
        buf[k + 1] = 45 if e < 0 else 43
        k += 2
        ae = -e if e < 0 else e
        if ae >= 100:
            buf[k] = 48 + ae // 100
            k += 1
        buf[k] = 48 + (ae // 10) % 10
        buf[k + 1] = 48 + ae % 10
        k += 2
    return k, True


@njit(cache=True)
def _rows_kernel(X, ints):
    """The CSV rows "x,y,...,i\\n" of the float columns X (n, m) and the int column ints
    (n,): (bytes, flat indices of the values left to Python, each a hole byte in order)."""
    n, m = X.shape
    buf = np.empty(n * (m * 20 + 22), dtype=np.uint8)
    dig = np.empty(12, dtype=np.uint8)        # the 12 digits of the value being written
    k = 0
    holes = np.empty(n * m, dtype=np.int64)   # the flat indices of the values left to Python
    nh = 0
    for i in range(n):
        for j in range(m):
            k, written = _put_float(buf, k, X[i, j], dig)
            if not written:
                holes[nh] = i * m + j
                nh += 1
            buf[k] = 44                         # ','
            k += 1
        v = ints[i]
        if v < 0:
            buf[k] = 45
            k += 1
            v = -v
        start = k
        while True:
            buf[k] = 48 + v % 10
            k += 1
            v //= 10
            if v == 0:
                break
        a, b = start, k - 1
        while a < b:
            buf[a], buf[b] = buf[b], buf[a]
            a += 1
            b -= 1
        buf[k] = 10
        k += 1
    return buf[:k], holes[:nh]


def format_rows(X, ints) -> str:
    """The lines "%.12g,...,%.12g,%d\\n" of the float rows X (n, m) and ints (n,), exactly as
    the % operator writes them."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    ints = np.ascontiguousarray(ints, dtype=np.int64)
    raw, holes = _rows_kernel(X, ints)
    text = raw.tobytes().decode("ascii")
    if not len(holes):
        return text
    parts = text.split(chr(_HOLE))
    out = [parts[0]]
    for v, p in zip(X.ravel()[holes].tolist(), parts[1:]):
        out.append("%.12g" % v)
        out.append(p)
    return "".join(out)
