"""Figures.  Only this module (and the CLI that calls it) imports matplotlib."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_run", "STATE_COLORS", "draw_ring"]

#: one colour per final state, shared by every figure
STATE_COLORS = {
    "star-hexagram": "#1f77b4", "daisy-hexagram": "#d62728", "3-loop-line": "#2ca02c",
    "3-loop-8": "#9467bd", "6-loop-8": "#8c564b", "other": "#7f7f7f",
    "returned": "#bcbd22", "unresolved": "#000000",
}


def _pi_axis(ax):
    ax.set_xlim(0, 1)
    ax.set_xlabel(r"bending angle $\Theta/\pi$")


def draw_ring(ax, P, view="top", color="k", loaded=None, lw=1.2):
    """Draw a centreline (m, 3) closed; view 'top' (y-z plane) or 'iso'."""
    Q = np.vstack([P, P[:1]])
    if view == "top":
        ax.plot(Q[:, 2], Q[:, 1], color=color, lw=lw)
        if loaded is not None:
            ax.plot(loaded[:, 2], loaded[:, 1], "o", color="#1f5fbf", ms=4)
        ax.set_aspect("equal")
    else:
        ax.plot(Q[:, 2], Q[:, 1], Q[:, 0], color=color, lw=lw)
        if loaded is not None:
            ax.plot(loaded[:, 2], loaded[:, 1], loaded[:, 0], "o", color="#1f5fbf", ms=4)
        r = np.max(np.abs(Q)) * 1.05
        ax.set_xlim(-r, r); ax.set_ylim(-r, r); ax.set_zlim(-r, r)
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=25, azim=-60)
    ax.set_axis_off()


def _loaded_points(t, point):
    qs = t.shape(point)
    B = qs.p[-1]
    return np.array([B, B * np.array([1, 1, -1])])


def plot_run(t, path: Path):
    """M-T and U-T curves with events marked, and the ring at T = 0, at M = 0 and at the end."""
    hist = t.path_frame("history")
    conn = t.path_frame("connected")
    fig = plt.figure(figsize=(12, 7.5), constrained_layout=True)
    gs = fig.add_gridspec(3, 3, height_ratios=[1.1, 1, 1])
    axM = fig.add_subplot(gs[0, 0:2]) if False else fig.add_subplot(gs[0, :2])
    axU = fig.add_subplot(gs[0, 2])
    for ax, col, lab in ((axM, "moment", r"$ML/GJ$"), (axU, "energy", r"$UL/GJ$")):
        ax.plot(conn.theta / math.pi, conn[col], color="0.7", lw=1.0, ls="--", label="connected path")
        for b, g in hist.groupby("branch"):
            ax.plot(g.theta / math.pi, g[col], color="C0", lw=1.8, label="loading history" if b == 0 else None)
        ax.set_ylabel(lab)
        _pi_axis(ax)
        ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    mx, zero = t._moment_events()
    if mx is not None:
        axM.plot(mx.point.T / math.pi, mx.point.M, "v", color="C1", label="M max")
    if zero is not None:
        axM.plot(zero.point.T / math.pi, 0, "o", color="C3", label="M = 0 (saddle)")
        axU.plot(zero.point.T / math.pi, zero.point.U, "o", color="C3")
    for e in t.connected.events:
        if e.kind == "fold":
            axM.plot(e.point.T / math.pi, e.point.M, "x", color="k")
    for L in t.snaps:
        axM.annotate("", xy=(L.theta_to / math.pi, L.point.M), xytext=(L.theta_from / math.pi, _m_at(t, L)),
                     arrowprops=dict(arrowstyle="->", ls="--", color="C0"))
    axM.legend(fontsize=8, loc="best")
    title = (f"{t.model.state}, {t.model.load} bend, $L\\kappa_n/2\\pi$ = {t.model.kn:.4g}: "
             f"{t.final_state}" + (" (edge contact)" if t.edge_contact else ""))
    b = t.barrier
    if b is not None:
        title += f", barrier $\\Delta UL/GJ$ = {b:.4g}"
    axM.set_title(title, fontsize=10, loc="left")
    shots = [("T = 0", t.connected.points[0])]
    if zero is not None:
        shots.append((f"M = 0, T = {zero.point.T / math.pi:.3f}$\\pi$", zero.point))
    if t.final is not None:
        shots.append((f"final, T = {t.final.T / math.pi:.3f}$\\pi$", t.final))
    for i, (lab, P) in enumerate(shots):
        ring = t.ring(P)
        ax = fig.add_subplot(gs[1, i])
        draw_ring(ax, ring, "top", loaded=_loaded_points(t, P))
        ax.set_title(lab + " (top)", fontsize=9)
        ax3 = fig.add_subplot(gs[2, i], projection="3d")
        draw_ring(ax3, ring, "iso", loaded=_loaded_points(t, P))
        ax3.set_title("isometric", fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _m_at(t, L):
    for p in t.history:
        for P in p.points[::-1]:
            if abs(P.T - L.theta_from) < 1e-12:
                return P.M
    return L.point.M
