"""What one training run computes once from its data and reads at every iteration.

The memo belongs to the run (:func:`impc.imperative.trainer.train` makes one and drops it
when it returns), not to the network: the denoiser's whole-flight windows (F, n_max, 6W) of a
default data set are ~32 MB, and a network kept after training (a stage's summary, an
evaluation) has no use for them. Every value is a function of the data (and of the network's
fixed architecture) only, so reading it back gives the bytes computing it again would: the
windows, the start-rate filter's torques and the parameters' classic target with its attitude.
"""

from __future__ import annotations

import torch
from torch import Tensor

from impc.dynamics.rotation import euler_to_matrix
from impc.dynamics.state import EULER
from impc.imperative.dataset import StepData
from impc.imperative.denoiser import ImuDenoiser
from impc.imperative.objectives import imu_next


class RunMemo:
    """The per-run constants of ``data``, each computed on first use.

    Args:
        data: the run's logged steps (every iteration reads the same flights).
    """

    def __init__(self, data: StepData) -> None:
        self.data = data
        self._windows: tuple[Tensor, Tensor] | None = None
        self._torque: Tensor | None = None
        self._classic: tuple[Tensor, Tensor] | None = None

    def flight_windows(self, net: ImuDenoiser) -> tuple[Tensor, Tensor]:
        """``net.flight_windows(data.imu)``: the debiased flights and their windows (they hold
        no weight, so they never change during the run)."""
        if self._windows is None:
            self._windows = net.flight_windows(self.data.imu)
        return self._windows

    def sample_torque(self) -> Tensor:
        """``data.sample_torque()`` (F, n_max, 3): what the start-rate filter reads."""
        if self._torque is None:
            self._torque = self.data.sample_torque()
        return self._torque

    def classic_next(self) -> tuple[Tensor, Tensor]:
        """``x^I_{k+1}`` (S, 12) of the raw samples from the logged estimate (the parameters'
        target: :func:`impc.imperative.trainer.classic_targets`) and its attitude (S, 3, 3)."""
        if self._classic is None:
            with torch.no_grad():
                x = imu_next(self.data, self.data.estimate, self.data.imu)
                self._classic = x, euler_to_matrix(x[..., EULER])
        return self._classic


__all__ = ["RunMemo"]
