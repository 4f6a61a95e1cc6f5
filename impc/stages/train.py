"""Stage ``train``: learn a variant from flight logs into ``<models_dir>/<variant>/``.

Reads section ``train`` (:class:`TrainStageConfig`) and ``paths`` of ``params.yaml``; reads
the flights under ``<sim_dir>/train`` (or ``data_dir``); writes atomically

* ``weights.safetensors``: ``log_mass``, ``log_chol_diag``, ``chol_off`` and the denoiser's
  tensors (``denoiser.*``);
* ``learned_params.json``: variant, objective, mass, inertia, errors vs the flights' true
  vehicle (when the metadata has it), attitude RMSE of the integrator on the flights;
* ``config.json``: the resolved config snapshot; ``curves.csv`` (DVC plots) and
  ``curves.png``; ``checkpoint.pt`` (resumable; a partial run keeps it in
  ``<models_dir>/.checkpoints/<variant>.pt`` and resumes from it). Its ``key`` is the run's
  :func:`~impc.imperative.checkpoint.run_key` (config and data).

``impc`` with its default, separable objective is assembled from ``<models_dir>/mpc_plus``
and ``<models_dir>/imu_plus`` when both were trained with its config on its data
(:mod:`impc.imperative.compose`: the same bytes as training it jointly); otherwise, or with
``reuse=False``, it is trained jointly.

Same config and logs → byte-identical ``weights``, ``learned_params.json``, ``curves.csv``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

from safetensors.torch import save_file

from impc.imperative.checkpoint import run_key
from impc.imperative.compose import CHECKPOINT, HALVES, assemble, half_config
from impc.imperative.dataset import StepData, load_steps
from impc.imperative.outputs import summary, tensors, write_curves
from impc.imperative.state import TrainState
from impc.imperative.trainer import Objective, Variant, save_checkpoint, train
from impc.io.atomic import atomic_dir
from impc.stages.sections import Paths, TrainStageConfig, load_stage

SECTION = "train"


def load_config(
    params: Path,
    overrides: list[str] | None = None,
    variant: Variant | None = None,
    objective: Objective | None = None,
) -> tuple[TrainStageConfig, Paths]:
    """Section ``train`` (with overrides; CLI variant/objective win) and :class:`Paths`."""
    cfg, paths = load_stage(TrainStageConfig, params, SECTION, overrides)
    upd = {k: v for k, v in (("variant", variant), ("objective", objective)) if v is not None}
    if upd:
        cfg = cfg.model_copy(update={"trainer": cfg.trainer.model_copy(update=upd)})
        cfg = TrainStageConfig.model_validate(cfg.model_dump())
    return cfg, paths


def _assembled(
    cfg: TrainStageConfig, paths: Paths, data: StepData, log: Callable[[str], None]
) -> TrainState | None:
    """iMPC from its trained halves (:mod:`impc.imperative.compose`), or None (train it)."""
    halves = {name: paths.models_dir / name for name in HALVES}
    keys = {name: run_key(half_config(cfg.trainer, name), data) for name in HALVES}
    state, why = assemble(cfg.trainer, halves, keys)
    log("impc: assembled from mpc_plus and imu_plus (its objective is separable)"
        if state is not None else f"impc: trained jointly ({why})")  # fmt: skip
    return state


def run(
    cfg: TrainStageConfig,
    paths: Paths,
    progress: Callable[[int, int, dict[str, float]], None] | None = None,
    *,
    reuse: bool = True,
    log: Callable[[str], None] = lambda _: None,
) -> Path:
    """Train ``cfg.trainer.variant`` and write its outputs; return the output folder.

    ``reuse``: assemble ``impc`` from its halves where it can (module docstring); ``log``
    is told which way it went.

    Raises:
        LogError: no logs, logs without /imu or /control, no ground truth for imu_plus(_start).
        ImpcError: a non-finite loss (the last good checkpoint is kept).
    """
    tc = cfg.trainer
    data_dir = cfg.data_dir if cfg.data_dir is not None else paths.sim_dir / "train"
    data = load_steps(data_dir, need_truth=tc.supervised_only)
    final = paths.models_dir / tc.variant
    ckpt = paths.models_dir / ".checkpoints" / f"{tc.variant}.pt"
    state = _assembled(cfg, paths, data, log) if reuse and tc.variant == "impc" else None
    if state is None:
        state = train(data, tc, checkpoint=ckpt, progress=progress)
    elif progress is not None:
        progress(state.iteration, tc.iterations, state.curves[-1])
    with atomic_dir(final) as out:
        save_file(tensors(state), str(out / "weights.safetensors"))
        text = json.dumps(summary(tc, state, data), indent=2, sort_keys=True) + "\n"
        (out / "learned_params.json").write_text(text, encoding="utf-8")
        snap = json.dumps(cfg.model_dump(mode="json"), indent=2, sort_keys=True) + "\n"
        (out / "config.json").write_text(snap, encoding="utf-8")
        write_curves(state, out, f"train {tc.variant} ({tc.objective})")
        save_checkpoint(state, out / CHECKPOINT, key=run_key(tc, data))
    if ckpt.exists():
        ckpt.unlink()
    shutil.rmtree(ckpt.parent, ignore_errors=True) if not any(ckpt.parent.glob("*")) else None
    return final


__all__ = ["SECTION", "TrainStageConfig", "load_config", "run"]
