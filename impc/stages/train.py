"""Stage ``train``: learn a variant from flight logs into ``<models_dir>/<variant>/``.

Reads section ``train`` (:class:`TrainStageConfig`) and ``paths`` of ``params.yaml``; reads
the flights under ``<sim_dir>/train`` (or ``data_dir``); writes atomically

* ``weights.safetensors``: ``log_mass``, ``log_chol_diag``, ``chol_off`` and the denoiser's
  tensors (``denoiser.*``);
* ``learned_params.json``: variant, objective, mass, inertia, errors vs the flights' true
  vehicle (when the metadata has it), attitude RMSE of the integrator on the flights;
* ``config.json``: the resolved config snapshot; ``curves.csv`` (DVC plots) and
  ``curves.png``; ``checkpoint.pt`` (resumable; a partial run keeps it in
  ``<models_dir>/.checkpoints/<variant>.pt`` and resumes from it).

Same config and logs → byte-identical ``weights``, ``learned_params.json``, ``curves.csv``.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

from safetensors.torch import save_file

from impc.imperative.dataset import load_steps
from impc.imperative.outputs import summary, tensors, write_curves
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


def run(
    cfg: TrainStageConfig,
    paths: Paths,
    progress: Callable[[int, int, dict[str, float]], None] | None = None,
) -> Path:
    """Train ``cfg.trainer.variant`` and write its outputs; return the output folder.

    Raises:
        LogError: no logs, logs without /imu or /control, no ground truth for imu_plus(_start).
        ImpcError: a non-finite loss (the last good checkpoint is kept).
    """
    tc = cfg.trainer
    data_dir = cfg.data_dir if cfg.data_dir is not None else paths.sim_dir / "train"
    data = load_steps(data_dir, need_truth=tc.supervised_only)
    final = paths.models_dir / tc.variant
    ckpt = paths.models_dir / ".checkpoints" / f"{tc.variant}.pt"
    state = train(data, tc, checkpoint=ckpt, progress=progress)
    with atomic_dir(final) as out:
        save_file(tensors(state), str(out / "weights.safetensors"))
        text = json.dumps(summary(tc, state, data), indent=2, sort_keys=True) + "\n"
        (out / "learned_params.json").write_text(text, encoding="utf-8")
        snap = json.dumps(cfg.model_dump(mode="json"), indent=2, sort_keys=True) + "\n"
        (out / "config.json").write_text(snap, encoding="utf-8")
        write_curves(state, out, f"train {tc.variant} ({tc.objective})")
        save_checkpoint(state, out / "checkpoint.pt")
    if ckpt.exists():
        ckpt.unlink()
    shutil.rmtree(ckpt.parent, ignore_errors=True) if not any(ckpt.parent.glob("*")) else None
    return final


__all__ = ["SECTION", "TrainStageConfig", "load_config", "run"]
