"""A trained denoiser as the simulator's onboard estimator (the "IMU⁺" of IMU⁺+MPC and iMPC).

Each 50 Hz control period the simulator hands over the period's raw samples; they are
corrected by the denoiser over causal windows (the same windows, replicate-padded at the
flight start, that training used) and integrated by the classic strapdown kernel. A denoiser
with a start bias (``imu_plus_start``) fits it on the first period's samples, the moment they
arrive, and takes it off every sample of the flight, those included (training did the same).
Where the model's ``learned_params.json`` holds an ``input_envelope``, a window outside it
blends its correction toward zero (:mod:`impc.imperative.envelope`): the classic integration
(of the start-debiased samples: the start bias is physics, not the network, and stays).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file

from impc.arrays import F64
from impc.errors import ImpcError
from impc.estimation.strapdown_fast import FastStrapdown
from impc.imperative.config import TrainerConfig
from impc.imperative.denoiser import ImuDenoiser
from impc.imperative.envelope import InputEnvelope, blend
from impc.sim.simulator import EstimatorFactory

WEIGHTS_FILE = "weights.safetensors"
CONFIG_FILE = "config.json"
LEARNED_FILE = "learned_params.json"
_PREFIX = "denoiser."


def load_denoiser(folder: Path) -> ImuDenoiser:
    """The denoiser saved by ``impc-pipeline train`` in ``folder`` (eval mode, config dtype)."""
    folder = Path(folder)
    try:
        snap = json.loads((folder / CONFIG_FILE).read_text(encoding="utf-8"))
        trainer = TrainerConfig.model_validate(snap["trainer"])
        weights = load_file(str(folder / WEIGHTS_FILE))
    except (OSError, KeyError, ValueError) as exc:
        raise ImpcError(f"cannot load the denoiser ({type(exc).__name__}: {exc})", folder) from None
    state = {k.removeprefix(_PREFIX): v for k, v in weights.items() if k.startswith(_PREFIX)}
    if not state:
        raise ImpcError("the model has no denoiser weights", folder)
    net = ImuDenoiser(trainer.denoiser, start_bias_samples=trainer.network_start_bias_samples)
    net.load_state_dict(state)
    net.eval()
    return net


def load_envelope(folder: Path, net: ImuDenoiser) -> InputEnvelope | None:
    """The ``input_envelope`` of ``folder``'s ``learned_params.json`` (None: the model has none,
    trained with ``fallback_ramp: null`` or before the envelope existed)."""
    path = Path(folder) / LEARNED_FILE
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        msg = f"cannot read the learned parameters ({type(exc).__name__})"
        raise ImpcError(msg, path) from None
    env = data.get("input_envelope") if isinstance(data, dict) else None
    if env is None:
        return None
    return InputEnvelope.from_json(env, 6 * net.config.window, path)


def fallback_weights(net: ImuDenoiser, envelope: InputEnvelope, imu: F64, dt_s: float) -> F64:
    """Held fall-back weight α̃ (B, n) of every sample of whole flights ``imu`` (B, n, 6),
    ``dt_s`` apart: the weights :class:`DenoisedStrapdown` applies to them, block by block."""
    with torch.no_grad():
        x = net.debias(torch.from_numpy(imu)).to(net.dtype)
        alpha = envelope.weight(net.windows(x).numpy())
    return envelope.held(alpha, np.zeros(alpha.shape[0]), dt_s)


class DenoisedStrapdown:
    """Denoise each block of raw samples, then integrate it (numpy in, numpy out).

    Args:
        net: the trained denoiser.
        R0_wb, v0_w, p0_w: (B, 3, 3), (B, 3), (B, 3) true initial state.
        envelope: the training windows' envelope (None: always the network's correction).
    """

    def __init__(
        self, net: ImuDenoiser, R0_wb: F64, v0_w: F64, p0_w: F64,
        envelope: InputEnvelope | None = None,
    ) -> None:  # fmt: skip
        self.net = net
        self.envelope = envelope
        self._alpha = np.zeros(R0_wb.shape[0])  # held α̃ of the last sample integrated
        self.inner = FastStrapdown(R0_wb, v0_w, p0_w)
        self._history: F64 | None = None  # (B, W-1, 6) (debiased) samples before the block
        self._bias: F64 | None = None  # (B, 6) the start bias, from the first block

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """Correct and integrate (B, n, 3) gyro (rad/s) and accelerometer (m/s²) samples."""
        raw = np.concatenate((gyro, accel), -1)  # (B, n, 6)
        W = self.net.config.window
        n0 = self.net.start_bias_samples
        if n0:
            if self._bias is None:
                if raw.shape[1] < n0:
                    raise ImpcError(f"the start bias needs {n0} samples in the first block, "
                                    f"got {raw.shape[1]}")  # fmt: skip
                self._bias = self.net.start_bias(torch.from_numpy(raw)).numpy()
            raw = raw - self._bias[:, None]
        if self._history is None:
            self._history = np.repeat(raw[:, :1], W - 1, axis=1)
        seq = np.concatenate((self._history, raw), 1)  # (B, W-1+n, 6)
        with torch.inference_mode():
            # Only the n new samples' windows (the network's own windowing would build all).
            seq_t = torch.from_numpy(seq).to(self.net.dtype)
            wins = self.net.windows(seq_t)[:, W - 1 :]  # (B, n, 6W)
            out = self.net.correct(torch.from_numpy(raw), wins)
            if self.envelope is None:
                fixed = out.imu.numpy()
            else:
                alpha = self.envelope.held(self.envelope.weight(wins.numpy()), self._alpha, dt_s)
                self._alpha = alpha[:, -1]
                fixed = blend(raw, out.correction.numpy(), alpha)
        self._history = seq[:, seq.shape[1] - (W - 1) :]
        self.inner.update_block(
            np.ascontiguousarray(fixed[..., :3]), np.ascontiguousarray(fixed[..., 3:]), dt_s
        )

    def state12(self) -> F64:
        """Current estimate (B, 12)."""
        return self.inner.state12()


def load_denoised_estimator(folder: Path) -> EstimatorFactory:
    """An estimator factory for the simulator from a trained model folder."""
    net = load_denoiser(folder)
    envelope = load_envelope(folder, net)

    def make(R0: F64, v0: F64, p0: F64) -> DenoisedStrapdown:
        return DenoisedStrapdown(net, R0, v0, p0, envelope)

    return make


def load_fallback_rate(folder: Path) -> Callable[[F64, F64, float], F64] | None:
    """Per-flight fall-back rate (mean α̃ over a flight's samples) of ``folder``'s model, from
    the flights' raw IMU and its sample period; None when the model has no envelope."""
    net = load_denoiser(folder)
    envelope = load_envelope(folder, net)
    if envelope is None:
        return None

    def rate(gyro: F64, accel: F64, dt_s: float) -> F64:
        alpha = fallback_weights(net, envelope, np.concatenate((gyro, accel), -1), dt_s)
        out: F64 = alpha.mean(-1)
        return out

    return rate


__all__ = [
    "DenoisedStrapdown",
    "fallback_weights",
    "load_denoised_estimator",
    "load_denoiser",
    "load_envelope",
    "load_fallback_rate",
]
