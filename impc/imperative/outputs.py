"""What a trained bi-level model writes: its tensors, its curves and its summary.

Shared by the stages ``train`` and ``train_rounds`` (``weights.safetensors``,
``curves.csv``/``.png``, ``learned_params.json``), so that neither stage imports the other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from impc.imperative.dataset import StepData
from impc.imperative.envelope import fit_envelope
from impc.imperative.trainer import (
    TrainerConfig,
    TrainState,
    attitude_rmse_rad,
    corrected_imu,
    param_errors,
)
from impc.report.figures import curves

CURVES_FILE = "curves.csv"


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
        "objective": cfg.objective if not cfg.supervised_only else "supervised",
        "mass_kg": float(m),
        "inertia_kgm2": [[float(v) for v in row] for row in J.tolist()],
        "errors": {k: v for k, v in param_errors(state.params, truth).items() if "err" in k},
        "true_vehicle": None if truth is None else {
            "mass_kg": truth.mass_kg, "inertia_kgm2": [list(r) for r in truth.inertia_kgm2]},
        "attitude_rmse_rad": {"integrator": rmse, "classic": classic},
        "steps": data.n_steps,
        "flights": len(data.names),
        "iterations": state.iteration,
    } | _start_bias(state) | _envelope(cfg, state, data)  # fmt: skip


def _start_bias(state: TrainState) -> dict[str, object]:
    """``start_bias_samples``: the samples each flight's gyro bias is fitted on (imu_plus_start)."""
    net = state.denoiser
    return {} if net is None or not net.start_bias_samples else {
        "start_bias_samples": net.start_bias_samples}  # fmt: skip


def _envelope(cfg: TrainerConfig, state: TrainState, data: StepData) -> dict[str, object]:
    """``input_envelope``: the windows of every sample the network was trained on."""
    net = state.denoiser
    if net is None or cfg.fallback_ramp is None:
        return {}
    with torch.no_grad():
        windows = net.flight_windows(data.imu)[1][data.flight[:, None], data.sample_index]
    env = fit_envelope(windows.numpy(), cfg.fallback_margin, cfg.fallback_ramp, cfg.fallback_hold_s)
    return {"input_envelope": env.to_json()}


__all__ = ["CURVES_FILE", "summary", "tensors", "write_curves"]
