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

import numpy as np
import torch
from safetensors.torch import save_file

from impc.config import load_section
from impc.imperative.dataset import StepData, load_steps
from impc.imperative.trainer import (
    Objective,
    TrainerConfig,
    TrainState,
    Variant,
    attitude_rmse_rad,
    corrected_imu,
    param_errors,
    save_checkpoint,
    train,
)
from impc.io.atomic import atomic_dir
from impc.report.figures import curves
from impc.stages.sections import TrainPaths, TrainStageConfig

CURVES_FILE = "curves.csv"


def load_config(
    params: Path,
    overrides: list[str] | None = None,
    variant: Variant | None = None,
    objective: Objective | None = None,
) -> tuple[TrainStageConfig, TrainPaths]:
    """Sections ``train`` (with overrides; CLI variant/objective win) and ``paths``."""
    cfg = load_section(TrainStageConfig, params, "train", overrides)
    upd = {k: v for k, v in (("variant", variant), ("objective", objective)) if v is not None}
    if upd:
        cfg = cfg.model_copy(update={"trainer": cfg.trainer.model_copy(update=upd)})
        cfg = TrainStageConfig.model_validate(cfg.model_dump())
    return cfg, load_section(TrainPaths, params, "paths")


def tensors(state: TrainState) -> dict[str, torch.Tensor]:
    """The tensors ``weights.safetensors`` holds: the parameters' and the denoiser's."""
    out = {k: v.detach().contiguous() for k, v in state.params.state_dict().items()}
    if state.denoiser is not None:
        out |= {f"denoiser.{k}": v.detach().contiguous() for k, v in
                state.denoiser.state_dict().items()}  # fmt: skip
    return out


def write_curves(state: TrainState, out: Path, title: str) -> None:
    """``curves.csv`` (every curve row) and ``curves.png`` (|relative errors| or the loss)."""
    rows = state.curves
    keys = list(rows[0]) if rows else ["iteration", "loss"]
    lines = [",".join(keys)] + [",".join(f"{r.get(k, float('nan')):.10g}" for k in keys)
                                 for r in rows]  # fmt: skip
    (out / CURVES_FILE).write_text("\n".join(lines) + "\n", encoding="utf-8")
    it = np.array([r["iteration"] for r in rows], dtype=np.float64)
    errs = [(k, np.abs(np.array([r[k] for r in rows]))) for k in keys if k.endswith("_err")]
    ys = errs or [("loss", np.array([r["loss"] for r in rows]))]
    curves(it, ys, out / "curves.png", title, "iteration", "|relative error|", logy=True)


def summary(cfg: TrainerConfig, state: TrainState, data: StepData) -> dict[str, object]:
    """What ``learned_params.json`` holds."""
    with torch.no_grad():
        m, J = state.params()
        rmse = attitude_rmse_rad(data, corrected_imu(state, data))
        classic = attitude_rmse_rad(data, data.imu)
    truth = data.true_vehicle()
    return {
        "variant": cfg.variant,
        "objective": cfg.objective if cfg.variant != "imu_plus" else "supervised",
        "mass_kg": float(m),
        "inertia_kgm2": [[float(v) for v in row] for row in J.tolist()],
        "errors": {k: v for k, v in param_errors(state.params, truth).items() if "err" in k},
        "true_vehicle": None if truth is None else {
            "mass_kg": truth.mass_kg, "inertia_kgm2": [list(r) for r in truth.inertia_kgm2]},
        "attitude_rmse_rad": {"integrator": rmse, "classic": classic},
        "steps": data.n_steps,
        "flights": len(data.names),
        "iterations": state.iteration,
    }  # fmt: skip


def run(
    cfg: TrainStageConfig,
    paths: TrainPaths,
    progress: Callable[[int, int, dict[str, float]], None] | None = None,
) -> Path:
    """Train ``cfg.trainer.variant`` and write its outputs; return the output folder.

    Raises:
        LogError: no logs, logs without /imu or /control, no ground truth for imu_plus.
        ImpcError: a non-finite loss (the last good checkpoint is kept).
    """
    tc = cfg.trainer
    data_dir = cfg.data_dir if cfg.data_dir is not None else paths.sim_dir / "train"
    data = load_steps(data_dir, need_truth=tc.variant == "imu_plus")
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


__all__ = [
    "TrainPaths", "TrainStageConfig", "load_config", "run", "summary", "tensors", "write_curves",
]  # fmt: skip
