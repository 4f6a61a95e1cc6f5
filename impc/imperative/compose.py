r"""iMPC assembled from its two halves: mpc_plus's parameters and imu_plus's network.

With ``impc_coupling: decoupled`` and no consistency term (the defaults), iMPC's loss is a sum
of two terms on disjoint tensors: mpc_plus's residual on the classic samples reads only the
parameters θ, and the AirIMU supervision (weight 1) reads only the network. The loop clips no
gradient and Adam updates each coordinate from its own gradient, under one cosine schedule
per group. So every iterate of θ is mpc_plus's and every iterate of the network is
imu_plus's, provided the two runs draw the same seeded subsets: the parameters' path draws
none when ``steps_per_batch`` is 0, and the network's draws come from the same generator in
the same order in both runs. The curve rows add the two losses the same way the joint run
adds its two terms.

Measured on the default study: the joint run's ``weights.safetensors`` equals mpc_plus's
tensors and imu_plus's network bit for bit, and :func:`assemble` writes the joint run's
outputs to the byte (``tests/integration/test_train_stage.py``). The stage uses it when both
halves were trained on the same data with the same config (their checkpoints carry
:func:`~impc.imperative.checkpoint.run_key`), and trains jointly otherwise.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import torch

from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError
from impc.imperative.checkpoint import StaleCheckpointError, load_checkpoint
from impc.imperative.config import TrainerConfig
from impc.imperative.state import TrainState, make_state

#: The halves, in the order iMPC's optimiser holds their parameter groups.
HALVES = ("mpc_plus", "imu_plus")
CHECKPOINT = "checkpoint.pt"


def not_separable(cfg: TrainerConfig) -> str | None:
    """Why ``cfg``'s iMPC run is not the union of its halves' runs; None when it is."""
    if cfg.variant != "impc":
        return f"variant {cfg.variant} is not impc"
    if cfg.impc_coupling != "decoupled":
        return "impc_coupling joint couples the network and the parameters"
    if cfg.consistency_weight != 0:
        return "consistency_weight > 0 couples the network to the parameters"
    if cfg.steps_per_batch != 0:
        return "steps_per_batch > 0 interleaves the halves' subset draws"
    if cfg.supervised_weight != 1.0:
        return "supervised_weight != 1 scales the network's gradient (Adam's eps sees it)"
    return None


def half_config(cfg: TrainerConfig, variant: str) -> TrainerConfig:
    """``cfg`` with only the variant changed: the config a half must have been trained with."""
    return TrainerConfig.model_validate({**cfg.model_dump(), "variant": variant})


def _half(
    cfg: TrainerConfig, name: str, folder: Path, key: str, nominal: VehicleParams | None
) -> tuple[TrainState | None, str]:
    """The half ``name``'s final state from ``folder``'s checkpoint, or why it cannot serve."""
    if not (folder / CHECKPOINT).is_file():
        return None, f"no readable {name} checkpoint in {folder}"
    state = make_state(half_config(cfg, name), nominal)
    try:
        load_checkpoint(state, folder / CHECKPOINT, key=key)
    except StaleCheckpointError:
        return None, f"{name} in {folder} was trained with another config or data"
    except ImpcError:  # damaged: trained afresh, never trusted
        return None, f"no readable {name} checkpoint in {folder}"
    if state.iteration != cfg.iterations:
        return None, f"{name} in {folder} is unfinished"
    return state, ""


def _interned(d: dict[str, Any]) -> dict[str, Any]:
    """``d`` with interned keys, as a live optimiser's are: ``torch.save`` pickles a key
    once and refers back to it after, so only shared key objects give the joint run's bytes."""
    return {sys.intern(k): v for k, v in d.items()}


def _optimizer(mpc: dict[str, Any], imu: dict[str, Any]) -> dict[str, Any]:
    """The two halves' Adam states as one optimiser's, the network's indices after θ's."""
    offset = sum(len(g["params"]) for g in mpc["param_groups"])
    state = {int(k): _interned(v) for k, v in mpc["state"].items()}
    state.update({int(k) + offset: _interned(v) for k, v in imu["state"].items()})
    groups = [_interned(g) for g in mpc["param_groups"]]
    groups += [_interned({**g, "params": [p + offset for p in g["params"]]})
               for g in imu["param_groups"]]  # fmt: skip
    return {"state": state, "param_groups": groups}


def _share_defaults(opt: torch.optim.Optimizer) -> None:
    """Point each group's tuple settings (Adam's ``betas``) back at the optimiser's default
    object, as groups built by the optimiser share it (same pickled bytes, see _interned)."""
    for group in opt.param_groups:
        for k, v in group.items():
            default = opt.defaults.get(k)
            if isinstance(v, tuple) and v == default:
                group[k] = default


def _scheduler(mpc: dict[str, Any], imu: dict[str, Any]) -> dict[str, Any] | None:
    """One cosine schedule over both groups; None if the halves' schedules differ."""
    per_group = ("base_lrs", "_last_lr")
    if {k: v for k, v in mpc.items() if k not in per_group} != {
        k: v for k, v in imu.items() if k not in per_group
    }:
        return None
    return {**mpc, **{k: list(mpc[k]) + list(imu[k]) for k in per_group if k in mpc}}


def assemble(
    cfg: TrainerConfig,
    halves: dict[str, Path],
    keys: dict[str, str],
    nominal: VehicleParams | None = None,
) -> tuple[TrainState | None, str]:
    """iMPC's final training state from its halves' final checkpoints, or why not.

    Args:
        cfg: iMPC's trainer config (:func:`not_separable` must be None).
        halves: ``mpc_plus`` and ``imu_plus`` -> their output folders (``checkpoint.pt``).
        keys: the same -> the :func:`~impc.imperative.checkpoint.run_key` each half must
            carry (its :func:`half_config` on the data iMPC trains on).
        nominal: the vehicle the initial guess scales.

    Returns:
        ``(state, "")``, or ``(None, reason)`` when a half is missing, unreadable, of another
        config or data, or unfinished: the caller then trains jointly.
    """
    if (why := not_separable(cfg)) is not None:
        return None, why
    loaded: dict[str, TrainState] = {}
    for name in HALVES:
        half, why = _half(cfg, name, halves[name], keys[name], nominal)
        if half is None:
            return None, why
        loaded[name] = half
    mpc, imu = loaded["mpc_plus"], loaded["imu_plus"]
    assert imu.denoiser is not None  # imu_plus has one
    sched = _scheduler(mpc.scheduler.state_dict(), imu.scheduler.state_dict())
    if sched is None:
        return None, "the halves' schedules differ"
    state = make_state(cfg, nominal)
    assert state.denoiser is not None  # impc has one
    state.params.load_state_dict(mpc.params.state_dict())
    state.denoiser.load_state_dict(imu.denoiser.state_dict())
    state.optimizer.load_state_dict(
        _optimizer(mpc.optimizer.state_dict(), imu.optimizer.state_dict())
    )
    _share_defaults(state.optimizer)
    state.scheduler.load_state_dict(sched)
    state.generator.set_state(imu.generator.get_state())  # only the network's subsets draw
    state.iteration = cfg.iterations
    # the joint run's row: loss = U + supervised_weight * supervision, then θ's metrics
    state.curves = [{**m, "loss": m["loss"] + cfg.supervised_weight * i["loss"]}
                    for m, i in zip(mpc.curves, imu.curves, strict=True)]  # fmt: skip
    return state, ""


__all__ = ["CHECKPOINT", "HALVES", "assemble", "half_config", "not_separable"]
