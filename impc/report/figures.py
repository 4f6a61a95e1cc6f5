"""Matplotlib figures (PNG, Agg backend, deterministic metadata)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from impc.arrays import F64
from impc.io.atomic import atomic_file

_AXES = ("roll φ", "pitch θ", "yaw ψ")
# Fixed PNG metadata: no software version or date inside, so same data -> same bytes.
PNG_METADATA = {"Software": None}


def save_png(fig: Figure, path: Path) -> None:
    """Write ``fig`` atomically as a PNG with fixed metadata, then close it."""
    with atomic_file(Path(path)) as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata=PNG_METADATA)
    plt.close(fig)


def attitude_response(
    t_s: F64,
    euler_true_deg: F64,
    path: Path,
    title: str,
    euler_est_deg: F64 | None = None,
    t_est_s: F64 | None = None,
    band_deg: float = 1.5,
    settling_time_s: float | None = None,
) -> None:
    """Attitude vs time per axis (truth solid, estimate dashed) with the ±band around 0.

    Args:
        t_s: (n,) truth times, s.
        euler_true_deg: (n, 3) true roll, pitch, yaw, degrees.
        path: PNG path.
        title: figure title.
        euler_est_deg: optional (m, 3) estimated attitude, degrees, at ``t_est_s`` (m,).
        band_deg: half-width of the settling band, degrees.
        settling_time_s: marked with a vertical line when given.
    """
    fig, ax = plt.subplots(figsize=(7.0, 3.6), layout="constrained")
    colors = ("tab:red", "tab:green", "tab:blue")
    for i, (name, c) in enumerate(zip(_AXES, colors, strict=True)):
        ax.plot(t_s, euler_true_deg[:, i], color=c, lw=1.4, label=f"{name} true")
        if euler_est_deg is not None and t_est_s is not None:
            ax.plot(t_est_s, euler_est_deg[:, i], color=c, lw=0.9, ls="--", label=f"{name} IMU")
    ax.axhspan(-band_deg, band_deg, color="0.85", zorder=0, label=f"±{band_deg}°")
    if settling_time_s is not None and np.isfinite(settling_time_s):
        ax.axvline(settling_time_s, color="0.3", lw=0.8, ls=":", label="settling time")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("attitude (deg)")
    ax.set_title(title)
    ax.legend(ncols=4, fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    save_png(fig, path)


def curves(
    x: F64,
    ys: Sequence[tuple[str, F64]],
    path: Path,
    title: str,
    xlabel: str,
    ylabel: str,
    logy: bool = False,
) -> None:
    """Several labelled curves over one x axis (learning curves, parameter convergence)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    for label, y in ys:
        ax.plot(x, y, lw=1.3, label=label)
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_png(fig, path)


__all__ = ["PNG_METADATA", "attitude_response", "curves", "save_png"]
