"""Figures of the twin's evaluation (issue 15): metrics per cell, and one cell's flights.

PNGs through :func:`impc.report.figures.save_png` (Agg backend, fixed metadata: same data,
same bytes). Each figure function returns the arrays it plotted, so a test can hold them
against the tables.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
import polars as pl
from scipy.spatial.transform import Rotation

from impc.arrays import F64
from impc.report.figures import save_png
from impc.sim.plant import SimResult

METRICS_FIGURE = "twin_metrics.png"
ATTITUDE_FIGURE = "twin_attitude_20deg.png"
ATTITUDE_CELL = ("initial", 20.0)
_PANELS = (("rmse_deg", "attitude RMSE (°)", "angle_rmse_deg"),
           ("settling_time_s", "settling time (s)", "settling_median_s"))  # fmt: skip
_AXES = ("roll φ", "pitch θ", "yaw ψ")


def metric_bars(
    agg: pl.DataFrame, labels: Mapping[str, str], tracking: Mapping[str, Any], path: Path
) -> dict[str, Any]:
    """Mean ± std over the seeds of each row's RMSE and ST per cell, the log's own PX4
    tracking as a reference line where measured.

    Args:
        agg: :func:`impc.report.tables.aggregate` of the flights (variant, kind, level).
        labels: the row label of each variant, in the order drawn.
        tracking: the log's tracking (``angle_rmse_deg``, ``settling_median_s``) or
            ``not_measured``.

    Returns:
        ``cells`` (the x labels) and, per metric column and variant, ``{col: {variant:
        (mean (n_cells,), std (n_cells,))}}`` as plotted (NaN: no flight of the cell held),
        and ``reference`` per metric column (None: not drawn).
    """
    keys = agg.select("kind", "level").unique(maintain_order=True).rows()
    cells = [f"{k} {lvl:g}" for k, lvl in keys]
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 3.8), layout="constrained")
    x = np.arange(len(keys), dtype=np.float64)
    width = 0.8 / max(len(labels), 1)
    out: dict[str, Any] = {"cells": cells, "reference": {}}
    for ax, (col, ylabel, ref_key) in zip(axes, _PANELS, strict=True):
        per: dict[str, tuple[F64, F64]] = {}
        for n, (variant, label) in enumerate(labels.items()):
            mean, std = np.full(len(keys), np.nan), np.full(len(keys), np.nan)
            for i, (kind, level) in enumerate(keys):
                row = agg.filter((pl.col("variant") == variant) & (pl.col("kind") == kind)
                                 & (pl.col("level") == level)).to_dicts()  # fmt: skip
                if row and row[0][f"{col}_mean"] is not None:
                    mean[i] = row[0][f"{col}_mean"]
                    std[i] = row[0][f"{col}_std"] if row[0][f"{col}_std"] is not None else 0.0
            per[variant] = (mean, std)
            at = x + (n - (len(labels) - 1) / 2) * width
            ax.bar(at, np.nan_to_num(mean), width, yerr=np.nan_to_num(std), capsize=3,
                   label=label)  # fmt: skip
            for xi in at[np.isnan(mean)]:  # no flight of the cell gave a value (table: ✗)
                ax.annotate("✗", (float(xi), 0.0), ha="center", va="bottom", fontsize=10)
        ref = tracking.get(ref_key)
        out["reference"][col] = float(ref) if isinstance(ref, int | float) else None
        if out["reference"][col] is not None:
            ax.axhline(out["reference"][col], color="0.2", ls="--", lw=1.0,
                       label="the log's own PX4 controller")  # fmt: skip
        out[col] = per
        ax.set_xticks(x, cells, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=7)
    fig.suptitle("On the twin: mean ± std over the seeds that kept control (✗: no value)")
    save_png(fig, path)
    return out


def _euler_deg(res: SimResult, i: int) -> F64:
    r = Rotation.from_quat(res.gt_state[i, :, 6:10], scalar_first=True)
    out: F64 = np.degrees(r.as_euler("ZYX")[:, ::-1])
    return out


def attitude_pair(
    kept: Mapping[str, SimResult], labels: Mapping[str, str], path: Path, title: str
) -> dict[str, F64]:
    """The true attitude vs time of seed 0 of each row in one cell (row solid / dashed).

    Returns:
        ``t_s`` and, per variant, the plotted (n, 3) roll, pitch, yaw in degrees.
    """
    fig, ax = plt.subplots(figsize=(7.0, 3.6), layout="constrained")
    colours = ("tab:red", "tab:green", "tab:blue")
    out: dict[str, F64] = {}
    for ls, (variant, label) in zip(("-", "--", ":"), labels.items(), strict=False):
        res = kept.get(variant)
        if res is None:
            continue
        out["t_s"] = res.t_gt_ns / 1e9
        out[variant] = _euler_deg(res, 0)
        for i, (axis, c) in enumerate(zip(_AXES, colours, strict=True)):
            ax.plot(out["t_s"], out[variant][:, i], color=c, ls=ls, lw=1.2, label=f"{label} {axis}")
    ax.axhspan(-1.5, 1.5, color="0.85", zorder=0, label="±1.5° (ST band)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("true attitude (deg)")
    ax.set_title(title)
    ax.legend(ncols=2, fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    save_png(fig, path)
    return out


def twin_figures(
    agg: pl.DataFrame,
    kept: Mapping[str, Mapping[tuple[str, float], SimResult]],
    labels: Mapping[str, str],
    tracking: Mapping[str, Any],
    out: Path,
) -> list[tuple[str, str]]:
    """Both figures into the folder ``out``; (caption, file name) of each written."""
    metric_bars(agg, labels, tracking, out / METRICS_FIGURE)
    written = [("Attitude RMSE and settling time per cell, both rows", METRICS_FIGURE)]
    cell = {v: k[ATTITUDE_CELL] for v, k in kept.items() if ATTITUDE_CELL in k}
    if cell:
        attitude_pair(cell, labels, out / ATTITUDE_FIGURE,
                      "From 20° on all axes (seed 0): nominal solid, twin dashed")  # fmt: skip
        written.append(("Attitude from 20° on all axes, both rows (seed 0)", ATTITUDE_FIGURE))
    return written


__all__ = ["ATTITUDE_CELL", "attitude_pair", "metric_bars", "twin_figures"]
