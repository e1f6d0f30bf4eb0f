"""Figures of the decide stage: the rates against time with their limits (like Figs. 10–11)."""

from __future__ import annotations

import os

import numpy as np

from .._io import atomic_path
from .decider import STATE_NAMES, DecisionTimeline

__all__ = ["plot_timeline"]


def plot_timeline(timeline: DecisionTimeline, path: str | os.PathLike[str], *, title: str | None = None) -> None:
    """Draw ``dx, dy, dS_x, dS_y`` against time with ``±x_LIM`` / ``±S_LIM`` and the decision marked.

    Circles mark the first sample where each rate leaves its band (as in Figs. 10–11); a vertical line
    marks the first decision. With ``size_rates`` other than ``'image'`` the size panels also draw the
    rates the size rule compared with ``S_LIM`` (``dsx_decision``, ``dsy_decision``), and the circle
    marks theirs. Written atomically (format from the suffix of ``path``).
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    c = timeline.columns
    t = c["t"]
    fig, axes = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    spec = [("dx", "x_lim", "dx/dt [px/s]"), ("dy", "x_lim", "dy/dt [px/s]"),
            ("dsx", "s_lim", "dS_x/dt [px/s]"), ("dsy", "s_lim", "dS_y/dt [px/s]")]
    fd = timeline.first_decision
    corrected = timeline.config.size_rates != "image" and "dsx_decision" in c
    for ax, (key, lim_key, label) in zip(axes, spec, strict=True):
        r = c[key]
        lim = c[lim_key]
        ax.plot(t, r, "b-", lw=1.2, label=key)
        if corrected and key in ("dsx", "dsy"):
            r = c[f"{key}_decision"]
            ax.plot(t, r, "c-", lw=1.2, label=f"{key} ({timeline.config.size_rates}), compared with S_LIM")
            ax.legend(fontsize=7, loc="upper left")
        ax.plot(t, lim, "r--", lw=1.0, label=f"±{lim_key}")
        ax.plot(t, -lim, "r--", lw=1.0)
        out = np.isfinite(r) & (np.abs(r) > lim)
        if out.any():
            i = int(np.argmax(out))
            ax.plot(t[i], r[i], "ko", mfc="none", ms=9)
        if fd is not None:
            ax.axvline(fd[0], color="g" if fd[1] == STATE_NAMES[1] else "m", lw=1.0)
        finite = np.isfinite(r)
        lim_max = float(np.nanmax(lim)) if np.isfinite(lim).any() else 1.0
        peak = float(np.abs(r[finite]).max()) if finite.any() else lim_max
        # keep the limits readable when a rate explodes near the collision (as in Figs. 10-11)
        span = 1.15 * max(2.5 * lim_max, min(peak, 8.0 * lim_max))
        ax.set_ylim(-span, span)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    head = title or "Decision variables and limits"
    head += f" — first decision: {fd[1]} at t = {fd[0]:.3f} s" if fd else " — undecided"
    axes[0].set_title(head, fontsize=10)
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp)
    finally:
        plt.close(fig)
