"""Stage ``train_real``: real logs, replay objective (and ground truth).

Real PX4 logs carry normalised thrust and torque setpoints whose physical scales are unknown
(ingest records that). For every source of ``sources`` this stage

1. fits the gains from normalised thrust to specific force and from normalised torque to
   angular acceleration per axis by least squares (the replay objective in closed form,
   :mod:`impc.reallog.effectiveness`) on the first part of the flight;
2. trains the IMU denoiser jointly with those gains on the replay residual
   (:mod:`impc.reallog.replay`, ``replay.enabled``);

and reports the held-out one-step errors of ω and specific force for the initial guess, the
gains alone and the gains with the denoiser. For every source of ``attitude_sources`` (logs
with ground truth, e.g. PX4 SITL) it trains the denoiser supervised on the true attitude
and reports the held-out attitude-estimation RMSE before and after
(:mod:`impc.reallog.attitude`).

Reads section ``train_real`` and ``paths``; writes atomically into
``<models_dir>/effectiveness/``: ``<source>.json`` (the report), ``<source>.<part>.safetensors``
(the denoiser's tensors, ``part`` ∈ {replay, attitude}) and ``<source>.<part>.csv`` (its
training curve). Same config and logs → byte-identical files (fixed seeds, no timings).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import save_file

from impc.imperative.denoiser import ImuDenoiser
from impc.io.atomic import atomic_dir
from impc.io.reader import read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_IMU
from impc.reallog.attitude import (
    attitude_report,
    train_supervised,
    truth_track,
)
from impc.reallog.effectiveness import fit_report
from impc.reallog.replay import replay_data, replay_report, train_replay
from impc.stages.sections import Paths, TrainRealConfig, load_stage

SECTION = "train_real"
OUT_NAME = "effectiveness"
Tick = Callable[[int, int, dict[str, float]], None]
TaskFactory = Callable[[str, int], Tick]


def load_config(params: Path, overrides: list[str] | None = None) -> tuple[TrainRealConfig, Paths]:
    """Section ``train_real`` (with overrides) and :class:`Paths`."""
    return load_stage(TrainRealConfig, params, SECTION, overrides)


@contextmanager
def _rich_progress() -> Iterator[TaskFactory]:
    """A rich progress bar; yields ``task(description, total)`` → a progress callback."""
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn
    from rich.progress import Progress as RichProgress

    with RichProgress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("loss {task.fields[loss]}"), transient=True) as bar:  # fmt: skip

        def task(description: str, total: int) -> Tick:
            tid = bar.add_task(description, total=total, loss="-")

            def tick(done: int, _total: int, row: dict[str, float]) -> None:
                bar.update(tid, completed=done, loss=f"{row['loss']:.4g}")

            return tick

        yield task


def _tensors(den: ImuDenoiser) -> dict[str, torch.Tensor]:
    return {f"denoiser.{k}": v.detach().contiguous() for k, v in den.state_dict().items()}


def _csv(rows: list[dict[str, float]]) -> str:
    keys = list(rows[0]) if rows else ["iteration", "loss"]
    lines = [",".join(keys)] + [",".join(f"{r[k]:.10g}" for k in keys) for r in rows]
    return "\n".join(lines) + "\n"


def _summary(rep: dict[str, Any]) -> dict[str, object]:
    """Held-out one-step RMSE of ω and f_z: initial guess / gains / gains + denoiser."""
    out: dict[str, object] = {}
    for key, src in (("initial_guess", rep["heldout_initial"]), ("gains", rep["heldout_fitted"])):
        out[key] = {k: v for k, v in src.items() if k != "heldout_steps"}
    if "replay" in rep:
        for key in ("heldout_vs_raw_imu", "heldout_vs_denoised_imu"):
            src = rep["replay"][key]
            out[f"gains_denoiser_{key[8:]}"] = {
                k: v for k, v in src.items() if k != "heldout_steps"
            }
    return out


def run(
    cfg: TrainRealConfig, paths: Paths, progress: TaskFactory | None = None
) -> dict[str, dict[str, object]]:
    """Fit every source; write the reports and weights atomically; return the reports.

    Args:
        cfg: section ``train_real``.
        paths: section ``paths``.
        progress: ``task(description, total)`` → per-iteration callback (None: a rich bar).

    Raises:
        LogError: a source without /imu or /control, or an attitude source without
            /ground_truth ("<source>: no ground truth for the attitude RMSE ...").
    """
    if progress is None:
        with _rich_progress() as task:
            return run(cfg, paths, task)
    reports: dict[str, dict[str, Any]] = {}
    files: dict[str, str | dict[str, torch.Tensor]] = {}
    for name in cfg.sources:
        flight = read_flight(paths.real_dir / name, require=(TOPIC_IMU, TOPIC_CONTROL))
        data = replay_data(flight)
        rep: dict[str, Any] = fit_report(data.steps, cfg.effectiveness)
        if cfg.replay.enabled:
            tick = progress(f"{name}: replay (gains + denoiser)", cfg.replay.iterations)
            res = train_replay(data, cfg.effectiveness, cfg.replay, tick)
            rep["replay"] = replay_report(data, res, cfg.effectiveness)
            rep["replay"]["config"] = cfg.replay.model_dump(mode="json")
            if flight.ground_truth is not None:
                tt = truth_track(flight, name, cfg.attitude.holdout_fraction)
                rep["replay"]["attitude"] = attitude_report(tt, res.denoiser)
            files[f"{name}.replay.safetensors"] = _tensors(res.denoiser)
            files[f"{name}.replay.csv"] = _csv(res.curves)
        if name in cfg.attitude_sources:
            tt = truth_track(flight, name, cfg.attitude.holdout_fraction)
            tick = progress(f"{name}: supervised denoiser", cfg.attitude.iterations)
            den, curves = train_supervised(tt, cfg.attitude, tick)
            rep["attitude"] = attitude_report(tt, den)
            rep["attitude"]["config"] = cfg.attitude.model_dump(mode="json")
            files[f"{name}.attitude.safetensors"] = _tensors(den)
            files[f"{name}.attitude.csv"] = _csv(curves)
        rep["heldout_summary"] = _summary(rep)
        reports[name] = rep
    with atomic_dir(paths.models_dir / OUT_NAME) as out:
        for name, rep in reports.items():
            text = json.dumps(rep, indent=2, sort_keys=True) + "\n"
            (out / f"{name}.json").write_text(text, encoding="utf-8")
        for fname, blob in files.items():
            if isinstance(blob, str):
                (out / fname).write_text(blob, encoding="utf-8")
            else:
                save_file(blob, str(out / fname))
    return reports


__all__ = ["OUT_NAME", "SECTION", "TrainRealConfig", "load_config", "run"]
