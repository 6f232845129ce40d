"""Figures of the whole-ring stability analysis: eigenvalues against kn, the critical modes,
and the design chart of the stable bands.  Drawing only (numbers come from
engine/stability.py)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from ..engine.states import STATE_NAMES, state_title  # noqa: E402
from . import savefigs  # noqa: E402
from .drawing import LABEL_KN, STATE_COLORS, style  # noqa: E402

__all__ = ["plot_eigenvalues", "plot_mode", "plot_stability_map"]

_CLASS_COLORS = {0: "#1f77b4", 1: "#ff7f0e", 2: "#2ca02c", 3: "#d62728"}
_LABEL = {k: state_title(v) for k, v in STATE_NAMES.items()}
#: one colour per basic state: the drawing layer's outcome colours
STATE_BAND_COLORS = {k: STATE_COLORS[v] for k, v in STATE_NAMES.items() if v in STATE_COLORS}


def _save(fig, paths):
    """Byte-stable files (figures.savefig: no date or software stamp, fixed SVG salt)."""
    savefigs(fig, paths, dpi=110)
    plt.close(fig)


def plot_eigenvalues(rows, info: dict, paths):
    """Lowest out-of-plane eigenvalue of every Bloch class against kn (index 0 solid, the
    next dashed), the lowest in-plane one (dotted: independent of kn), the stable range."""
    with style():
        fig, ax = plt.subplots(figsize=(7.0, 4.2))
        kn = np.array([r["kn"] for r in rows])
        for m, col in _CLASS_COLORS.items():
            for plane, ls_idx in (("out", {0: "-", 1: "--"}), ("in", {0: ":"})):
                for idx, ls in ls_idx.items():
                    sel = [(r["kn"], r["eigenvalue"]) for r in rows
                           if r["plane"] == plane and r["m"] == m and r["index"] == idx]
                    if not sel:
                        continue
                    x, y = np.array(sel).T
                    lab = (f"out of plane, m = {m}" + (" (+-)" if m in (1, 2) else "")) if (plane == "out" and idx == 0) else (
                        f"in plane, m = {m}" if plane == "in" else None)
                    ax.plot(x, y, ls, color=col, lw=1.4 if idx == 0 else 0.9, label=lab,
                            alpha=1.0 if plane == "out" else 0.6)
        lo, hi = info.get("kn_lower"), info.get("kn_upper")
        if lo is not None and hi is not None:
            ax.axvspan(lo, hi, color="0.92", zorder=0)
            for v in (lo, hi):
                ax.axvline(v, color="0.4", lw=0.8)
        ax.axhline(0.0, color="k", lw=0.8)
        low = [r["eigenvalue"] for r in rows if r["plane"] == "out" and r["index"] == 0]
        top = max(5.0, float(np.percentile(low, 60)) * 1.5) if low else 10.0
        ax.set_ylim(min(-0.25 * top, min(low) if low else -1), top)
        ax.set_xlim(kn.min(), kn.max())
        ax.set_xlabel(LABEL_KN)
        ax.set_ylabel(r"eigenvalue of $\delta^2U$  ($GJ/L^3$ per unit $\theta^2$)")
        st = info.get("state", "")
        ax.set_title(f"{_LABEL.get(st, st)}: lowest eigenvalues per Bloch class "
                     f"(stable {lo:.4f} .. {hi:.4f})" if lo is not None and hi is not None else st, fontsize=10)
        ax.legend(fontsize=7, ncol=2, loc="upper center")
        fig.tight_layout()
        _save(fig, paths)


def plot_mode(mode: dict, info: dict, paths, amplitude: float = 0.12):
    """The critical mode on the whole ring: top view coloured by the out-of-plane
    deflection w (passes of the 3-loop states drawn slightly apart), an oblique view of
    the deflected ring, and w and the twist theta3 along the rod."""
    with style():
        x, y, phi = mode["x"], mode["y"], mode["phi"]
        w, th3, s = mode["w"], mode["theta3"], mode["s"]
        L = s[-1] + (s[1] - s[0])
        x = x - x.mean(); y = y - y.mean()
        size = max(np.ptp(x), np.ptp(y), 1e-9)
        passes = int(info.get("turning", 1))
        # offset the passes of a multi-covered ring along the in-plane normal
        off = (np.floor(s / L * passes) - (passes - 1) / 2) * 0.02 * size if passes > 1 else 0.0
        xo = x + off * np.sin(phi)
        yo = y - off * np.cos(phi)
        fig = plt.figure(figsize=(10.5, 3.6))
        ax1 = fig.add_subplot(1, 3, 1)
        pts = np.stack([np.append(xo, xo[0]), np.append(yo, yo[0])], axis=1)
        segs = np.stack([pts[:-1], pts[1:]], axis=1)
        sc = LineCollection(segs, cmap="coolwarm", norm=plt.Normalize(-1, 1), linewidths=2.2)
        sc.set_array(w)
        ax1.add_collection(sc)
        pad = 0.05 * size
        ax1.set_xlim(pts[:, 0].min() - pad, pts[:, 0].max() + pad)
        ax1.set_ylim(pts[:, 1].min() - pad, pts[:, 1].max() + pad)
        ax1.set_aspect("equal"); ax1.set_axis_off()
        fig.colorbar(sc, ax=ax1, fraction=0.046, pad=0.02, label="w / max|w|")
        ax1.set_title("top view, colour: out-of-plane w", fontsize=9)
        ax2 = fig.add_subplot(1, 3, 2)
        z = amplitude * size * w
        # oblique view: azimuth 30 deg, elevation 25 deg, drawn as a 2-D projection (fast)
        ca, sa, ce, se = np.cos(0.52), np.sin(0.52), np.cos(0.44), np.sin(0.44)

        def proj(px, py, pz):
            return px * ca - py * sa, (px * sa + py * ca) * se + pz * ce
        u0, v0 = proj(xo, yo, 0.0 * z)
        u1, v1 = proj(xo, yo, z)
        ax2.plot(np.append(u0, u0[0]), np.append(v0, v0[0]), color="0.75", lw=0.8)
        ax2.plot(np.append(u1, u1[0]), np.append(v1, v1[0]), color="k", lw=1.2)
        ax2.set_aspect("equal")
        ax2.set_axis_off()
        ax3 = fig.add_subplot(1, 3, 3)
        ax3.plot(s / L, w, "k-", lw=1.2, label="w (deflection)")
        t = th3 / max(np.abs(th3).max(), 1e-300)
        ax3.plot(s / L, t, "-", color="#d62728", lw=1.0, label=r"$\theta_3$ (twist angle)")
        for c in range(1, 6):
            ax3.axvline(c / 6, color="0.85", lw=0.7)
        ax3.set_xlim(0, 1)
        ax3.set_xlabel("s / total length (cells: half edge, corner, half edge)")
        ax3.legend(fontsize=7, loc="upper right")
        ax3.set_title("along the rod (normalised)", fontsize=9)
        ci = info.get("class_info", {})
        fig.suptitle(f"{_LABEL.get(info.get('state'), info.get('state'))}, {info.get('end')} limit kn = "
                     f"{info.get('kn', float('nan')):.6f}: out-of-plane mode, Bloch m = {ci.get('class')}"
                     + (f" ({ci.get('parity_mid_edge')} about the mid-edge mirror)" if ci.get("parity_mid_edge") else " (+-m pair)")
                     + ("" if ci.get("seen_by_quarter_model") else "; invisible to the quarter model"), fontsize=10)
        fig.subplots_adjust(left=0.02, right=0.98, bottom=0.16, top=0.84, wspace=0.25)
        _save(fig, paths)


def plot_stability_map(rows, windows, paths, xkey: str = "h_over_t", xlabel: str = "h / t",
                       title: str = "Stable natural-curvature bands of the four planar states"):
    """Bands kn_lower..kn_upper of every state against h/t (or nu), the line's band in the
    common convention (-kn), and the window where all four are stable at once."""
    with style():
        fig, ax = plt.subplots(figsize=(7.2, 4.8))
        states = [s for s in STATE_BAND_COLORS if any(r["state"] == s for r in rows)]
        for s in states:
            sel = sorted((r[xkey], r["kn_lower"], r["kn_upper"]) for r in rows
                         if r["state"] == s and r["kn_lower"] is not None and r["kn_upper"] is not None)
            if not sel:
                continue
            xv, lo, hi = np.array(sel).T
            if s == "line":
                lo, hi = -hi, -lo
            col = STATE_BAND_COLORS[s]
            ax.fill_between(xv, lo, hi, color=col, alpha=0.18, lw=0)
            ax.plot(xv, lo, color=col, lw=1.2)
            ax.plot(xv, hi, color=col, lw=1.2, label=_LABEL[s] + (" (as -kn)" if s == "line" else ""))
        wv = sorted((x, w[0], w[1]) for x, w in windows.items() if w is not None)
        if wv:
            xv, lo, hi = np.array(wv).T
            ax.fill_between(xv, lo, hi, facecolor="none", edgecolor="k", hatch="////", lw=0.8,
                            label="all four stable")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(LABEL_KN + " (star, daisy, 8 convention)")
        ax.set_title(title, fontsize=10)
        ax.legend(fontsize=8, loc="best")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        _save(fig, paths)
