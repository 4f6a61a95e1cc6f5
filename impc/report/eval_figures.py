"""The evaluation's figures: paper Fig. 2a and Fig. 3, estimation error, learned parameters."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import polars as pl
import torch
from matplotlib.figure import Figure

from impc.dynamics.rotation import quat_to_euler
from impc.metrics.attitude import attitude_error_deg
from impc.report.figures import attitude_response, save_png
from impc.report.paper import VARIANT_LABELS
from impc.sim.simulator import SimResult

Kept = dict[str, dict[tuple[str, float], SimResult]]
CURVES_FILE = "curves.csv"


def _euler_deg(res: SimResult, i: int) -> np.ndarray:
    out: np.ndarray = np.degrees(quat_to_euler(torch.from_numpy(res.gt_state[i, :, 6:10])).numpy())
    return out


def _fig2a(kept: Kept, out: Path) -> list[tuple[str, str]]:
    for v in ("impc", "imu_mpc_plus", "imu_plus_mpc", "imu_mpc"):
        res = kept.get(v, {}).get(("initial", 20.0))
        if res is not None:
            name = "fig2a_attitude_20deg.png"
            attitude_response(res.t_gt_ns / 1e9, _euler_deg(res, 0), out / name,
                              f"{VARIANT_LABELS[v]}: attitude from 20° on all axes (seed 0)",
                              np.degrees(res.estimate[0, :, 3:6]), res.t_ctrl_ns / 1e9)  # fmt: skip
            return [(f"Attitude response from 20° ({VARIANT_LABELS[v]}), paper Fig. 2a", name)]
    return []


FIG3_SPEEDS_M_S = (10.0, 15.0, 20.0, 35.0, 45.0)
LOSS_TILT_DEG = 60.0


def _fig3_flights(kept: Kept, kind: str) -> list[tuple[str, float, SimResult]]:
    """(variant, speed, result) of the first seed of every Fig. 3 speed flown, by speed."""
    shown = [v for v in ("impc", "ppo") if v in kept] or list(kept)[:1]
    out = []
    for v in shown:
        seen: set[float] = set()
        for (k, lvl), res in sorted(kept[v].items(), key=lambda item: item[0][1]):
            if k in (kind, f"sweep_{kind}") and lvl in FIG3_SPEEDS_M_S and lvl not in seen:
                seen.add(lvl)
                out.append((v, lvl, res))
    return out


def _fig3(kept: Kept, out: Path) -> list[tuple[str, str]]:
    """Pitch under gusts: held flights at their own scale (top), lost ones on ±90° (bottom).

    A held response is about a degree while a lost flight leaves ±60°, so one axis shows
    neither; colour is the wind speed, line style the variant, legends sit beside the axes.
    """
    flights = {kind: _fig3_flights(kept, kind) for kind in ("impulse", "step")}
    if not any(flights.values()):
        return []
    colours = dict(zip(FIG3_SPEEDS_M_S, plt.get_cmap("viridis")(np.linspace(0, 0.9, 5)),
                       strict=True))  # fmt: skip
    styles = dict(zip(("impc", "ppo"), ("-", "--"), strict=True))
    fig, axes = plt.subplots(2, 2, figsize=(12.0, 6.4), layout="constrained", sharex=True)
    for col, kind in enumerate(("impulse", "step")):
        held_ax, lost_ax = axes[0, col], axes[1, col]
        for v, lvl, res in flights[kind]:
            t_s = res.t_gt_ns / 1e9
            euler = _euler_deg(res, 0)
            label = f"{VARIANT_LABELS[v]} {lvl:g} m/s"
            kw = {"color": colours[lvl], "ls": styles.get(v, ":"), "lw": 1.2}
            if not res.lost[0]:
                held_ax.plot(t_s, euler[:, 1], label=label, **kw)
                continue
            tilt = np.abs(euler[:, :2]).max(-1)
            k = int(np.argmax(tilt > LOSS_TILT_DEG)) if (tilt > LOSS_TILT_DEG).any() else -1
            lost_ax.plot(t_s[: k + 1 if k >= 0 else None],
                         np.clip(euler[: k + 1 if k >= 0 else None, 1], -90, 90),
                         label=f"{label}, lost at {t_s[k]:.2f} s", **kw)  # fmt: skip
            lost_ax.plot(t_s[k], np.clip(euler[k, 1], -90, 90), "x", color=colours[lvl], ms=8)
        held_ax.set_title(f"{kind} gust at 0.2 s: flights that held (own scale)")
        lost_ax.set_title(f"{kind} gust: flights that lost control (× = tilt > 60°)")
        for y in (-LOSS_TILT_DEG, LOSS_TILT_DEG):
            lost_ax.axhline(y, color="0.5", lw=0.8, ls=":")
        lost_ax.set_ylim(-90, 90)
        if not lost_ax.lines[2:]:
            lost_ax.text(0.5, 0.5, "no flight lost", transform=lost_ax.transAxes,
                         ha="center", va="center", color="0.4")  # fmt: skip
        lost_ax.set_xlabel("time (s)")
        for ax in (held_ax, lost_ax):
            ax.grid(alpha=0.3)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    axes[0, 0].set_ylabel("pitch θ (deg)")
    axes[1, 0].set_ylabel("pitch θ (deg)")
    save_png(fig, out / "fig3_pitch_wind.png")
    return [("Pitch response under impulse and step gusts, paper Fig. 3", "fig3_pitch_wind.png")]


def _finish(fig: Figure, drawn: bool, labels: tuple[str, str, str], legend_size: int,
            path: Path, caption: str) -> list[tuple[str, str]]:  # fmt: skip
    """Label (x, y, title), grid, legend and save a one-axes figure; ``[]`` if nothing was drawn."""
    if not drawn:
        plt.close(fig)
        return []
    ax = fig.axes[0]
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_title(labels[2])
    ax.grid(alpha=0.3)
    ax.legend(fontsize=legend_size)
    save_png(fig, path)
    return [(caption, path.name)]


def _estimation_error(kept: Kept, out: Path) -> list[tuple[str, str]]:
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    drawn = False
    for v, cells in kept.items():
        res = cells.get(("initial", 20.0))
        if res is None or v == "ppo":
            continue
        per = len(res.t_imu_ns) // max(1, len(res.t_ctrl_ns))
        q_true = res.gt_state[:, ::per][:, : len(res.t_ctrl_ns), 6:10]
        e_true = quat_to_euler(torch.from_numpy(q_true)).numpy()
        err = np.abs(attitude_error_deg(res.estimate[..., 3:6], e_true))  # (B, n, 3)
        ax.plot(res.t_ctrl_ns / 1e9, np.radians(err).max(-1).mean(0) * 1e3,
                label=VARIANT_LABELS[v])  # fmt: skip
        drawn = True
    labels = ("time (s)", "max-axis attitude error (1e-3 rad)",
              "IMU attitude-estimation error, 20° start (mean over seeds)")  # fmt: skip
    return _finish(fig, drawn, labels, 8, out / "estimation_error.png",
                   "Attitude-estimation error over time")  # fmt: skip


def _learned(models_dir: Path, out: Path) -> list[tuple[str, str]]:
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    drawn = False
    for model in ("mpc_plus", "impc"):
        path = Path(models_dir) / model / CURVES_FILE
        if not path.is_file():
            continue
        df = pl.read_csv(path)
        x = "iteration" if "iteration" in df.columns else df.columns[0]
        for col in df.columns:
            if col.endswith("_err"):
                y = 100.0 * df[col].abs().to_numpy()
                ax.plot(df[x].to_numpy(), y, lw=1.1, label=f"{model}: {col.removesuffix('_err')}")
                drawn = True
    if drawn:
        ax.set_yscale("log")
    labels = ("training step", "|parameter error| (%)", "Learned mass and inertia: convergence")
    return _finish(fig, drawn, labels, 7, out / "learned_params.png",
                   "Learned-parameter convergence")  # fmt: skip


def write_figures(kept: Kept, models_dir: Path, out: Path) -> list[tuple[str, str]]:
    """Write every figure that the flown variants allow; return (title, file name) pairs."""
    return (
        _fig2a(kept, out) + _fig3(kept, out) + _estimation_error(kept, out)
        + _learned(models_dir, out)
    )  # fmt: skip


__all__ = ["write_figures"]
