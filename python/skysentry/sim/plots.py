"""Plots of one encounter: top and side views with and without avoidance (matplotlib, Agg)."""

from __future__ import annotations

import os
from typing import Any

from .._io import atomic_path
from ..errors import InvalidValueError
from .core import EncounterResult

__all__ = ["plot_encounter"]


def plot_encounter(result: EncounterResult, path: str | os.PathLike[str], *, title: str = "") -> None:
    """Top view (east–north) and side view (north–altitude) of a recorded encounter, written atomically."""
    tr = result.trajectory
    if tr is None:
        raise InvalidValueError("result: was not recorded (run with record=True)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    own, no, intr = tr["own"], tr["own_no_avoid"], tr["intruder"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 5))
    kw: dict[str, Any] = {"lw": 1.5}
    ax1.plot(no[:, 1], no[:, 0], "k--", label="own, no avoidance", **kw)
    ax1.plot(own[:, 1], own[:, 0], "b-", label="own, with avoidance", **kw)
    ax1.plot(intr[:, 1], intr[:, 0], "r-", label="intruder", **kw)
    if result.decision_time is not None:
        k = int(min(len(own) - 1, round(result.decision_time / (tr["t"][1] - tr["t"][0]))))
        ax1.plot(own[k, 1], own[k, 0], "go", label=f"decision {result.decision} at {result.decision_time:.2f} s")
    ax1.set_xlabel("east [m]")
    ax1.set_ylabel("north [m]")
    ax1.set_title("top view")
    ax1.axis("equal")
    ax1.legend(fontsize=8)
    ax2.plot(no[:, 0], -no[:, 2], "k--", **kw)
    ax2.plot(own[:, 0], -own[:, 2], "b-", **kw)
    ax2.plot(intr[:, 0], -intr[:, 2], "r-", **kw)
    ax2.set_xlabel("north [m]")
    ax2.set_ylabel("altitude [m]")
    ax2.set_title(
        f"side view — min sep {result.min_sep_avoid_m:.1f} m (no avoidance {result.min_sep_no_avoid_m:.1f} m)"
    )
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
