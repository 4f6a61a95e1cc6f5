"""Figure of the open-loop replay: predicted vs logged body rates on a held-out stretch.

One column per log, one row per body axis; the gyro in black and, per model, the replayed
rate of each consecutive window (restarting from the gyro at the window's start), written
with :func:`impc.report.figures.save_png` (fixed PNG metadata: same data, same bytes).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt

from impc.arrays import F64
from impc.report.figures import save_png

_COLORS = {"nominal": "tab:orange", "one_step": "tab:blue", "twin": "tab:green"}


@dataclass(frozen=True)
class ReplayPanel:
    """One log: ``t_s`` (n,) and ``gyro_rad_s`` (n, 3) logged; ``replayed``: model ->
    (window times (w, s), replayed rates (w, s, 3))."""

    title: str
    t_s: F64
    gyro_rad_s: F64
    replayed: dict[str, tuple[F64, F64]] = field(default_factory=dict)


def replay_figure(panels: list[ReplayPanel], path: Path) -> None:
    """Write the figure (module docstring) to ``path`` (PNG)."""
    fig, axes = plt.subplots(3, len(panels), figsize=(5.2 * len(panels), 7.0),
                             layout="constrained", squeeze=False)  # fmt: skip
    for col, p in enumerate(panels):
        t0 = float(p.t_s[0])
        for a, ax_name in enumerate("xyz"):
            ax = axes[a, col]
            ax.plot(p.t_s - t0, p.gyro_rad_s[:, a], color="black", lw=1.0, label="logged gyro")
            for name, (tw, rates) in p.replayed.items():
                for w in range(len(tw)):
                    ax.plot(tw[w] - t0, rates[w, :, a], color=_COLORS.get(name, "tab:gray"),
                            lw=1.1, label=name if w == 0 else None)  # fmt: skip
            ax.set_ylabel(f"ω_{ax_name} (rad/s)")
            if a == 0:
                ax.set_title(p.title, fontsize=9)
            if a == 2:
                ax.set_xlabel("time into the held-out stretch (s)")
        axes[0, col].legend(fontsize=7, loc="upper right")
    save_png(fig, path)


__all__ = ["ReplayPanel", "replay_figure"]
