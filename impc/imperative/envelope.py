r"""The denoiser's input envelope and the out-of-distribution fall-back to the classic IMU.

Training records, per feature ``j`` of the normalised encoder windows it fed the network
(:meth:`~impc.imperative.denoiser.ImuDenoiser.windows`, float64), the mean ``μ_j`` and the
standard deviation ``σ_j``, and the largest per-window score it met,
``z_max = max_windows max_j |w_j − μ_j| / σ_j``. At run time a window's score ``z`` gives the
fall-back weight

    α = clip((z − (1 + margin) · z_max) / (ramp · z_max), 0, 1),

held for ``hold_s`` after it fell: ``α̃_i = max(α_i, α̃_{i−1} − dt / hold_s)`` (the
recovery from a gust the network never saw is as foreign to it as the gust, though each of
its windows may lie inside the per-feature envelope). The corrected sample is
``z_i + (1 − α̃_i) c_i``: the network's correction inside the envelope and its margin (α̃ = 0,
the same bytes as without a gate, so every training window and any window like them is
untouched), the classic integration's raw sample (α̃ = 1) from ``(1 + margin + ramp) · z_max``
on, a linear ramp between. The margin keeps held-out flights of the trained scenarios (whose
peaks exceed the training peak by a few percent) ungated. Deterministic (no sampling, no
clock) and cheap (per sample a subtraction, a division and a max over the 6W features).

Measured on the default study (docs/TRAINING.md, "Out-of-distribution fall-back"): the
held-out initial-attitude flights never reach the margin (α̃ = 0 at every sample); gusts of
15 m/s and more exceed it during the gust.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from impc.arrays import F64
from impc.errors import ImpcError

_STD_FLOOR = 1e-12  # a feature constant over every training window (σ = 0) gates on any change


@dataclass(frozen=True)
class InputEnvelope:
    """Per-feature mean and std of the training windows, their largest score, the ramp.

    Attributes:
        mean: (6W,) per-feature mean of the normalised windows.
        std: (6W,) per-feature standard deviation.
        z_max: the largest ``max_j |w_j − μ_j| / σ_j`` over the training windows.
        margin: the fall-back starts at ``(1 + margin) · z_max``...
        ramp: ...and is full at ``(1 + margin + ramp) · z_max``.
        hold_s: a fall-back decays back to the network over this time, s (0: at once).
    """

    mean: tuple[float, ...]
    std: tuple[float, ...]
    z_max: float
    margin: float
    ramp: float
    hold_s: float

    @cached_property
    def _mean_std(self) -> tuple[F64, F64]:
        return np.array(self.mean), np.maximum(np.array(self.std), _STD_FLOOR)

    def score(self, windows: npt.NDArray[np.floating[Any]]) -> F64:
        """``max_j |w_j − μ_j| / σ_j`` (...,) of windows (..., 6W), in float64."""
        mu, sd = self._mean_std
        out: F64 = np.abs((windows.astype(np.float64) - mu) / sd).max(-1)
        return out

    def weight(self, windows: npt.NDArray[np.floating[Any]]) -> F64:
        """Instantaneous fall-back weight α (...,) in [0, 1] of windows (..., 6W): 0 inside,
        1 far outside."""
        start = (1.0 + self.margin) * self.z_max
        width = max(self.ramp * self.z_max, _STD_FLOOR)
        return np.clip((self.score(windows) - start) / width, 0.0, 1.0)

    def held(self, alpha: F64, previous: F64, dt_s: float) -> F64:
        """``α̃`` (B, n) of consecutive samples' ``α`` (B, n) ``dt_s`` apart, after
        ``previous`` (B,): the held weight of the sample before them (0 at a flight start)."""
        if self.hold_s <= 0 or not (alpha.any() or previous.any()):
            return alpha  # no hold, or nothing to hold (inside the envelope)
        drop = dt_s / self.hold_s
        out = np.empty_like(alpha)
        last = previous.astype(np.float64)
        for i in range(alpha.shape[-1]):
            last = np.maximum(alpha[..., i], np.maximum(last - drop, 0.0))
            out[..., i] = last
        return out

    def to_json(self) -> dict[str, Any]:
        """JSON-safe form (``learned_params.json``'s ``input_envelope``)."""
        return {"mean": list(self.mean), "std": list(self.std), "z_max": self.z_max,
                "margin": self.margin, "ramp": self.ramp, "hold_s": self.hold_s}  # fmt: skip

    @classmethod
    def from_json(cls, data: Any, n_features: int, where: Path) -> InputEnvelope:
        """Parse :meth:`to_json`'s form; ``n_features``: 6W of the network it gates."""
        try:
            env = cls(tuple(float(v) for v in data["mean"]), tuple(float(v) for v in data["std"]),
                      float(data["z_max"]), float(data["margin"]), float(data["ramp"]),
                      float(data["hold_s"]))  # fmt: skip
        except (KeyError, TypeError, ValueError) as exc:
            msg = f"unreadable input_envelope ({type(exc).__name__}: {exc})"
            raise ImpcError(msg, where) from None
        if len(env.mean) != n_features or len(env.std) != n_features:
            raise ImpcError(
                f"input_envelope has {len(env.mean)} features, the denoiser {n_features}", where
            )
        return env


def fit_envelope(
    windows: npt.NDArray[np.floating[Any]], margin: float, ramp: float, hold_s: float
) -> InputEnvelope:
    """The envelope of training windows (..., 6W) (float64 statistics of their values)."""
    w = windows.astype(np.float64).reshape(-1, windows.shape[-1])
    mean, std = w.mean(0), w.std(0, ddof=1)
    env = InputEnvelope(tuple(mean.tolist()), tuple(std.tolist()), 0.0, margin, ramp, hold_s)
    return InputEnvelope(env.mean, env.std, float(env.score(w).max()), margin, ramp, hold_s)


def blend(raw: F64, correction: npt.NDArray[np.floating[Any]], alpha: F64) -> F64:
    """``raw + (1 − α) c`` (..., 6) in float64; where α is 0 the bytes of ``raw + c``."""
    return raw + (1.0 - alpha)[..., None] * correction.astype(np.float64)  # 1·c is c exactly


__all__ = ["InputEnvelope", "blend", "fit_envelope"]
