"""Resumable training checkpoints: weights-only on disk, resumed only by the same run.

A checkpoint holds the trainer's tensors, optimiser/scheduler state, generator state,
iteration and curves, plus the run's :func:`run_key` and the caller's ``extra`` data (the
rounds table), all in one file replaced by rename, so a kill leaves either the previous
checkpoint or the new one, never a mix. :func:`load_checkpoint` reads it with
``torch.load(weights_only=True)``: a pickled object in the file is refused, never built.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle  # only for its exception type: nothing here unpickles objects
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torch
from torch import Tensor

from impc.errors import ImpcError

if TYPE_CHECKING:
    from impc.dynamics.vehicle import VehicleParams
    from impc.imperative.config import TrainerConfig
    from impc.imperative.dataset import StepData
    from impc.imperative.state import TrainState


def run_key(cfg: TrainerConfig, data: StepData, nominal: VehicleParams | None = None) -> str:
    """Fingerprint of what a training run depends on (config, nominal vehicle, every tensor
    and number of ``data``): a checkpoint is resumed only by a run with the same key."""
    h = hashlib.sha256(cfg.model_dump_json().encode())
    h.update(repr(nominal).encode())
    for f in dataclasses.fields(data):
        value = getattr(data, f.name)
        h.update(f.name.encode())
        if isinstance(value, Tensor):
            h.update(str((value.dtype, tuple(value.shape))).encode())
            h.update(value.detach().cpu().contiguous().numpy().tobytes())
        else:
            h.update(repr(value).encode())
    return h.hexdigest()


def save_checkpoint(state: TrainState, path: Path, *, key: str = "", extra: Any = None) -> None:
    """Write a resumable checkpoint (torch.save) to ``path`` atomically.

    Only tensors, numbers, strings, lists and dicts go in, so :func:`load_checkpoint` reads
    it back with ``weights_only=True`` (no pickled objects, no code run on load).

    Args:
        state: what to save.
        path: the file (replaced by rename: a kill leaves the previous one or this one).
        key: the run's :func:`run_key` (empty: not checked on load).
        extra: caller's JSON-serialisable data saved in the same file (the rounds table).
    """
    blob = {
        "params": state.params.state_dict(),
        "denoiser": None if state.denoiser is None else state.denoiser.state_dict(),
        "optimizer": state.optimizer.state_dict(),
        "scheduler": state.scheduler.state_dict(),
        "generator": state.generator.get_state(),
        "iteration": state.iteration,
        # as JSON text: pickle shares repeated objects (the rows' keys) by reference, so the
        # same rows built afresh or read back from a checkpoint would give other bytes
        "curves": json.dumps(state.curves),
        "key": key,
        "extra": json.dumps(extra),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(blob, tmp)
    tmp.replace(path)


class StaleCheckpointError(ImpcError):
    """A checkpoint written by a run with another config or other data."""


_CHECKPOINT_KEYS = {
    "params",
    "denoiser",
    "optimizer",
    "scheduler",
    "generator",
    "iteration",
    "curves",
}  # fmt: skip  (``key`` and ``extra`` are newer, optional)


def load_checkpoint(state: TrainState, path: Path, *, key: str | None = None) -> Any:
    """Restore ``state`` in place from :func:`save_checkpoint`'s file; return its ``extra``.

    Args:
        state: restored in place.
        path: the checkpoint.
        key: the resuming run's :func:`run_key`; None: not checked.

    Raises:
        StaleCheckpointError: ``key`` differs from the one saved (``state`` untouched).
        ImpcError: the file is not a weights-only checkpoint (a pickled object is refused,
            never constructed) or is damaged.
    """
    try:
        blob = torch.load(path, weights_only=True, map_location="cpu")
    except pickle.UnpicklingError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "unpickling refused"
        raise ImpcError(f"checkpoint refused: not weights-only ({first})", path) from None
    except (OSError, RuntimeError, EOFError, ValueError) as exc:
        raise ImpcError(f"damaged checkpoint ({type(exc).__name__})", path) from None
    if not isinstance(blob, dict) or not set(blob) >= _CHECKPOINT_KEYS:
        raise ImpcError("not a training checkpoint (keys missing)", path)
    if key is not None and blob.get("key", "") != key:
        raise StaleCheckpointError("checkpoint of another config or other data", path)
    state.params.load_state_dict(blob["params"])
    if state.denoiser is not None and blob["denoiser"] is not None:
        state.denoiser.load_state_dict(blob["denoiser"])
    state.optimizer.load_state_dict(blob["optimizer"])
    state.scheduler.load_state_dict(blob["scheduler"])
    state.generator.set_state(blob["generator"])
    state.iteration = int(blob["iteration"])
    state.curves = list(_json(blob["curves"]))
    return _json(blob.get("extra"))


def _json(value: Any) -> Any:
    """A JSON-text field (or, from an older checkpoint, the plain object)."""
    return json.loads(value) if isinstance(value, str) else value


__all__ = ["StaleCheckpointError", "load_checkpoint", "run_key", "save_checkpoint"]
