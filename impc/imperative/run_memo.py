"""What one training run computes once from its data and reads at every iteration.

The memo belongs to the run (:func:`impc.imperative.trainer.train` makes one and drops it
when it returns), not to the network: the denoiser's whole-flight windows (F, n_max, 6W) of a
default data set are ~32 MB, and a network kept after training (a stage's summary, an
evaluation) has no use for them. Every value is a function of the data (and of the network's
fixed architecture) only, so reading it back gives the bytes computing it again would.
"""

from __future__ import annotations

from torch import Tensor

from impc.imperative.dataset import StepData
from impc.imperative.denoiser import ImuDenoiser


class RunMemo:
    """The per-run constants of ``data``, each computed on first use.

    Args:
        data: the run's logged steps (every iteration reads the same flights).
    """

    def __init__(self, data: StepData) -> None:
        self.data = data
        self._windows: tuple[Tensor, Tensor] | None = None

    def flight_windows(self, net: ImuDenoiser) -> tuple[Tensor, Tensor]:
        """``net.flight_windows(data.imu)``: the debiased flights and their windows (they hold
        no weight, so they never change during the run)."""
        if self._windows is None:
            self._windows = net.flight_windows(self.data.imu)
        return self._windows


__all__ = ["RunMemo"]
