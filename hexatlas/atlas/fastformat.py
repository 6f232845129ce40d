"""Floats to text as Python's "%.12g" writes them, compiled: the shape files' ~3000 values
per point cost ~0.3 us each through the % operator, about a tenth of a point's CPU.

For a value x, %.12g writes D = x * 10^(11 - e) rounded to an integer half-even (e the
decimal exponent of x after rounding, so that 10^11 <= D < 10^12), in fixed notation when
-4 <= e < 12, else as d.ddde+XX, trailing zeros dropped.  Python rounds the exact binary
value.  Here the product x * 10^p (p = 11 - e in [0, 22], where 10^p is a double exactly)
is formed exactly as a double plus an error term (Dekker's two-product), which decides
the rounding exactly, ties included.  Values outside that range (|x| < LOW or >= HIGH,
non-finite) are left to Python: the kernel marks their place and `format_rows` fills it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["format_rows", "python_formatted"]

_POW10 = np.array([10.0 ** k for k in range(23)])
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


#: the values the kernel writes: LOW <= |x| < HIGH (then 11 - e lies in [0, 22]); others,
#: and the non-finite, are Python's
LOW, HIGH = 1.1e-11, 1e12


@njit(cache=True)
def _digits12(ax, pow10):
    """(D, e) with D = round_half_even(ax * 10^(11 - e)) in [1e11, 1e12) and e the decimal
    exponent after rounding, for LOW <= ax < HIGH."""
    p = min(max(11 - int(math.floor(math.log10(ax))), 0), 22)
    for _ in range(4):                          # log10 may be off by one at a power of ten
        hi, lo = _two_product(ax, pow10[p])
        if (hi < 1e11 or (hi == 1e11 and lo < 0.0)) and p < 22:
            p += 1
            continue
        if (hi > 1e12 or (hi == 1e12 and lo >= 0.0)) and p > 0:
            p -= 1
            continue
        break
    e = 11 - p
    f = math.floor(hi)
    r = hi - f                                  # exact: hi < 2^40
    D = np.int64(f)
    if r > 0.5 or (r == 0.5 and (lo > 0.0 or (lo == 0.0 and D % 2 == 1))):
        D += 1
    if D >= 1000000000000:                      # rounded up to the next power of ten
        D //= 10
        e += 1
    return D, e


@njit(cache=True)
def _put_float(buf, k, x, pow10, dig):
    """Write x as %.12g into buf at k (dig: room for 12 digits); returns the new k, or -1 - k after writing a hole
    (the value is Python's to format)."""
    if x == 0.0:
        if math.copysign(1.0, x) < 0:
            buf[k] = 45                         # '-'
            k += 1
        buf[k] = 48
        return k + 1
    ax = abs(x)
    if not LOW <= ax < HIGH:                    # nan too
        buf[k] = _HOLE
        return -1 - (k + 1)
    D, e = _digits12(ax, pow10)
    if x < 0:
        buf[k] = 45
        k += 1
    for i in range(11, -1, -1):
        dig[i] = 48 + D % 10
        D //= 10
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
    return k


@njit(cache=True)
def _rows_kernel(X, ints, pow10):
    """The CSV rows "x,y,...,i\\n" of the float columns X (n, m) and the int column ints
    (n,): (bytes, number of holes)."""
    n, m = X.shape
    buf = np.empty(n * (m * 20 + 22), dtype=np.uint8)
    dig = np.empty(12, dtype=np.uint8)        # the 12 digits of the value being written
    k = 0
    holes = 0
    for i in range(n):
        for j in range(m):
            r = _put_float(buf, k, X[i, j], pow10, dig)
            if r < 0:
                k = -1 - r
                holes += 1
            else:
                k = r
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
    return buf[:k], holes


def format_rows(X, ints) -> str:
    """The lines "%.12g,...,%.12g,%d\\n" of the float rows X (n, m) and ints (n,), exactly as
    the % operator writes them."""
    X = np.ascontiguousarray(X, dtype=np.float64)
    ints = np.ascontiguousarray(ints, dtype=np.int64)
    raw, holes = _rows_kernel(X, ints, _POW10)
    text = raw.tobytes().decode("ascii")
    if not holes:
        return text
    # the values left to Python, in order: the non-finite ones and those outside the range
    parts = text.split(chr(_HOLE))
    flat = X.ravel()
    left = python_formatted(flat)
    vals = ["%.12g" % v for v in flat[left]]
    if len(vals) != len(parts) - 1:      # cannot happen (the kernel's test is the same): by Python
        return "".join(("%.12g," * X.shape[1] + "%d\n") % (*r, int(i)) for r, i in zip(X.tolist(), ints))
    out = [parts[0]]
    for v, p in zip(vals, parts[1:]):
        out.append(v)
        out.append(p)
    return "".join(out)


def python_formatted(flat):
    """Which of the values `flat` the kernel leaves to Python (a hole in its text)."""
    with np.errstate(invalid="ignore"):
        ax = np.abs(flat)
        return ~((ax >= LOW) & (ax < HIGH)) & (flat != 0)
