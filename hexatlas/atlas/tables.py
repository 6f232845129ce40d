"""Transition-range tables: maximal runs of equal outcome along kn (Figs. 6-7 as tables)."""
from __future__ import annotations

import math

import pandas as pd

from ..engine.states import state_title

__all__ = ["ranges", "ranges_markdown", "outcome_label", "normalize_contact", "symmetry_breaking_points",
           "symmetry_breaking_markdown"]

RANGE_COLUMNS = ["state", "load", "kn_min", "kn_max", "final_state", "edge_contact", "n_points"]


def outcome_label(final_state: str, edge_contact) -> str:
    if final_state == "3-loop-8" and edge_contact is not None and not _isnan(edge_contact):
        return "3-loop-8 " + ("with edge contact" if bool(edge_contact) else "without edge contact")
    return final_state


def _isnan(v):
    return isinstance(v, float) and math.isnan(v)


def normalize_contact(v):
    if v is None or _isnan(v) or v == "":
        return None
    if isinstance(v, str):
        return v.lower() == "true"
    return bool(v)


def ranges(df: pd.DataFrame) -> pd.DataFrame:
    """Maximal runs of equal (final_state, edge_contact) along kn, per state and load,
    in the order the states and loads appear in `df`."""
    rows = []
    for (state, load), g in df.groupby(["state", "load"], sort=False):
        g = g.sort_values("kn")
        cur = None
        for kn, final, contact in zip(g.kn.tolist(), g.final_state.tolist(), g.edge_contact.tolist()):
            out = (final, normalize_contact(contact))
            if cur is not None and out == cur["key"]:
                cur["kn_max"] = kn
                cur["n_points"] += 1
            else:
                if cur is not None:
                    rows.append(cur)
                cur = {"key": out, "state": state, "load": load, "kn_min": kn, "kn_max": kn,
                       "final_state": out[0], "edge_contact": out[1], "n_points": 1}
        if cur is not None:
            rows.append(cur)
    return pd.DataFrame([{k: r[k] for k in RANGE_COLUMNS} for r in rows], columns=RANGE_COLUMNS)


def ranges_markdown(rg: pd.DataFrame, title: str = "Transition ranges", note: str = "") -> str:
    """One Markdown table per state: load, kn range, final state, points."""
    lines = [f"# {title}", "",
             "Natural curvature L kappa_n / 2 pi (paper convention). Each range is a maximal run",
             "of sweep points with the same final state under a prescribed, increasing bending",
             "angle (snaps included)." + (f" {note}" if note else ""), ""]
    for state, g in rg.groupby("state", sort=False):
        title = state_title(state)
        lines += [f"## {title[:1].upper() + title[1:]}", "",
                  "| load | kn range | final state | points |", "|---|---|---|---|"]
        for _, r in g.iterrows():
            rng = f"{r.kn_min:.2f}" if r.kn_min == r.kn_max else f"{r.kn_min:.2f} – {r.kn_max:.2f}"
            lines.append(f"| {r.load} bend | {rng} | {outcome_label(r.final_state, r.edge_contact)} | {r.n_points} |")
        lines.append("")
    return "\n".join(lines)


def symmetry_breaking_points(df: pd.DataFrame) -> pd.DataFrame:
    """The sweep points whose ring leaves the symmetric path (engine/monitor.py): a class the
    quarter cannot see loses stability on the branch followed from T = 0, before the first
    snap (or the end of the path), while the symmetric class is still stable."""
    if "symmetry_breaking_theta" not in df:
        return df.iloc[0:0]
    hit = df[pd.to_numeric(df.symmetry_breaking_theta, errors="coerce").notna()]
    return hit[["state", "load", "kn", "symmetry_breaking_theta", "symmetry_breaking_class",
                "final_state", "snaps"]].reset_index(drop=True)


def symmetry_breaking_markdown(df: pd.DataFrame) -> str:
    """A section of ranges.md listing the points of `symmetry_breaking_points` (or saying
    that there are none)."""
    hit = symmetry_breaking_points(df)
    lines = ["## Where the ring leaves the symmetric path", "",
             "Whole-ring stability per symmetry class along the branch followed from T = 0 to the",
             "first snap (or to pi): the first T at which a class the quarter model cannot see",
             "(odd about the plane through the free end A, the loaded point B, or both) loses",
             "stability while the symmetric class is still stable.  The outcome listed for such a",
             "point is that of the symmetric path, which the ring leaves there.", ""]
    if hit.empty:
        return "\n".join(lines + ["None of the points leaves the symmetric path.", ""])
    lines += ["| initial state | load | kn | T / pi | class | symmetric outcome |", "|---|---|---|---|---|---|"]
    for _, r in hit.iterrows():
        lines.append(f"| {state_title(r.state)} | {r.load} bend | {r.kn:.2f} | "
                     f"{r.symmetry_breaking_theta / math.pi:.4f} | {r.symmetry_breaking_class} | {r.final_state} |")
    return "\n".join(lines + [""])
