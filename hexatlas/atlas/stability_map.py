"""The stability map: every basic state's stable kn range over a family of rings (h/t for a
strip, nu for a round wire), computed point by point (engine.stability.map_point) on a
process pool, and the window of kn in which all four states are stable at once."""
from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

from ..engine.stability import StabilityRing, common_window, map_point

__all__ = ["stability_map", "ring_family", "window_opening", "BASIC_STATES"]

BASIC_STATES = ("star", "daisy", "line", "eight")


def _point(args):
    state, ring = args
    return map_point(state, ring)


def stability_map(rings: list, states=BASIC_STATES, jobs: int = 1, key: str = "h_over_t"):
    """rows (one per state and ring, in order) and {x: window or None}, x = ring.<key>."""
    tasks = [(s, r) for r in rings for s in states]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            rows = list(ex.map(_point, tasks, chunksize=max(1, len(tasks) // (4 * jobs))))
    else:
        rows = [_point(t) for t in tasks]
    windows = {}
    for r in rings:
        x = getattr(r, "poisson" if key == "nu" else key)
        windows[x] = common_window([row for row in rows if row[key] == x], states)
    return rows, windows


def ring_family(section: str, values, base: StabilityRing) -> list:
    """Rings varying h/t (rectangle) or nu (circle) from `base`."""
    out = []
    for v in values:
        if section == "circle":
            out.append(StabilityRing(base.h_over_t, v, base.corner_radius_mm, base.edge_length_mm, "circle"))
        else:
            out.append(StabilityRing(v, base.poisson, base.corner_radius_mm, base.edge_length_mm, "rectangle"))
    return out


def window_opening(section: str, closed: float, opened: float, base: StabilityRing,
                   states=BASIC_STATES, xtol: float = 1e-6) -> float | None:
    """The h/t (or nu) between a closed and an open grid value where the common window
    opens: the root of min(upper limits) - max(lower limits), by Brent's method."""
    from ..engine.roots import brentq

    def gap(x):
        ring = ring_family(section, [x], base)[0]
        rows = [map_point(s, ring) for s in states]
        lows, highs = [], []
        for r in rows:
            if r["kn_lower"] is None or r["kn_upper"] is None:
                return -1.0
            lo, hi = r["kn_lower"], r["kn_upper"]
            if r["state"] == "line":
                lo, hi = -hi, -lo
            lows.append(lo); highs.append(hi)
        return min(highs) - max(lows)
    try:
        return brentq(gap, closed, opened, xtol=xtol)
    except ValueError:
        return None
