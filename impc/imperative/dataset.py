r"""Flight logs → training tensors: per flight raw IMU, per control step the logged data.

For control step k (time ``t_k`` of ``/control``) the period's IMU samples are those with
``t_k < t ≤ t_{k+1}`` (the simulator's IMU samples lie at the end of their 5 ms period, so
control k, applied over ``[t_k, t_{k+1})``, owns samples 4k+1..4k+4 in 1-based numbering).
A step enters the data set when its period holds exactly ``imu_per_step`` samples, the
estimate (and, when asked, the ground truth) exists at ``t_k`` and ``t_{k+1}``.

:class:`StepData` stacks every usable step of many flights (thousands per batch) together
with the raw IMU of all flights padded to one length, so a denoiser runs once over all
flights and the steps gather their corrected samples by index.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import torch
from torch import Tensor

from impc.arrays import F64, I64
from impc.dynamics.rotation import quat_to_euler, quat_to_matrix
from impc.dynamics.vehicle import VehicleParams
from impc.errors import LogError
from impc.io.flight import FlightLog, StateSeries
from impc.io.reader import find_flights, read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_GROUND_TRUTH, TOPIC_IMU


@dataclass(frozen=True)
class StepData:
    """Every usable control step of a set of flights, float64 torch tensors.

    Attributes:
        imu: (F, n_max, 6) raw [gyro rad/s, accel m/s²] per flight, zero-padded.
        imu_len: (F,) number of real IMU samples per flight.
        dt_imu_s: IMU sample period, s.
        dt_ctrl_s: control period, s.
        flight: (S,) flight index of each step.
        step: (S,) control-step index k of each step inside its flight.
        sample_index: (S, n) index of the period's samples in ``imu[flight]``.
        control: (S, 4) logged applied control u_k = [T (N), τ (N·m)].
        estimate: (S, 12) logged onboard (classic) estimate x^I_k.
        estimate_next: (S, 12) logged estimate x^I_{k+1}.
        truth: (S, 12) ground truth at t_k, or None.
        truth_next: (S, 12) ground truth at t_{k+1}, or None.
        truth_R: (S, 3, 3) true attitude at t_k, or None.
        truth_R_next: (S, 3, 3) true attitude at t_{k+1}, or None.
        names: flight names, (F,).
        vehicles: the true vehicle of each flight from its metadata (None when unknown).
        initial_states: (F, 12) state at each flight's first step (estimate; truth if any).
    """

    imu: Tensor
    imu_len: Tensor
    dt_imu_s: float
    dt_ctrl_s: float
    flight: Tensor
    step: Tensor
    sample_index: Tensor
    control: Tensor
    estimate: Tensor
    estimate_next: Tensor
    truth: Tensor | None
    truth_next: Tensor | None
    truth_R: Tensor | None  # noqa: N815
    truth_R_next: Tensor | None  # noqa: N815
    names: tuple[str, ...]
    vehicles: tuple[VehicleParams | None, ...]

    @property
    def n_steps(self) -> int:
        """Number of steps S."""
        return int(self.flight.shape[0])

    def window(self, imu: Tensor | None = None) -> Tensor:
        """The period samples (S, n, 6) of ``imu`` (F, n_max, 6) (default: raw)."""
        src = self.imu if imu is None else imu
        return src[self.flight.unsqueeze(-1), self.sample_index]

    def subset(self, idx: Tensor) -> StepData:
        """The steps ``idx`` (1-D long tensor); flights and IMU are shared."""

        def pick(t: Tensor | None) -> Tensor | None:
            return None if t is None else t[idx]

        return StepData(
            self.imu, self.imu_len, self.dt_imu_s, self.dt_ctrl_s, self.flight[idx],
            self.step[idx], self.sample_index[idx], self.control[idx], self.estimate[idx],
            self.estimate_next[idx], pick(self.truth), pick(self.truth_next),
            pick(self.truth_R), pick(self.truth_R_next), self.names, self.vehicles,
        )  # fmt: skip

    def sample_torque(self) -> Tensor:
        """(F, n_max, 3) body torque acting before each IMU sample, N·m.

        A sample of step k's period (``t_k < t ≤ t_{k+1}``) follows ``τ_k``; samples outside
        every usable period get 0.
        """
        F, n_max = self.imu.shape[:2]
        out = torch.zeros(F, n_max, 3, dtype=self.control.dtype)
        f = self.flight[:, None].expand_as(self.sample_index)
        out[f, self.sample_index] = self.control[:, None, 1:].expand(
            -1, self.sample_index.shape[1], 3
        )
        return out

    def true_vehicle(self) -> VehicleParams | None:
        """The flights' common true vehicle, or None if unknown or not common."""
        known = {v for v in self.vehicles if v is not None}
        if len(known) != 1 or None in self.vehicles:
            return None
        return next(iter(known))


def _state12(series: StateSeries, idx: I64) -> F64:
    q = torch.from_numpy(series.quat_wxyz[idx])
    e = quat_to_euler(q / q.norm(dim=-1, keepdim=True)).numpy()
    return np.concatenate(
        (series.position_m[idx], e, series.velocity_m_s[idx], series.omega_rad_s[idx]), -1
    )


def _match(t_ns: I64, targets: I64, tol_ns: int) -> tuple[I64, npt.NDArray[np.bool_]]:
    """Index of the sample nearest each target, and whether it is within ``tol_ns``."""
    j = np.clip(np.searchsorted(t_ns, targets), 1, max(len(t_ns) - 1, 1))
    j0 = np.clip(j - 1, 0, len(t_ns) - 1)
    j1 = np.clip(j, 0, len(t_ns) - 1)
    pick = np.where(np.abs(t_ns[j0] - targets) <= np.abs(t_ns[j1] - targets), j0, j1)
    return pick, np.abs(t_ns[pick] - targets) <= tol_ns


def _vehicle_of(meta: dict[str, Any]) -> VehicleParams | None:
    """The true vehicle written by the simulator into the flight metadata, if any."""
    v = meta.get("vehicle")
    if not isinstance(v, dict) or "mass_kg" not in v or "inertia_kgm2" not in v:
        return None
    known = set(VehicleParams.model_fields)
    kw: dict[str, Any] = {k: float(x) for k, x in v.items() if k in known and k != "inertia_kgm2"}
    kw["inertia_kgm2"] = tuple(tuple(float(a) for a in row) for row in v["inertia_kgm2"])
    return VehicleParams(**kw)


@dataclass(frozen=True)
class _FlightSteps:
    imu: F64
    sample_index: I64
    steps: I64
    control: F64
    est: F64
    est_next: F64
    truth: F64 | None
    truth_next: F64 | None
    R: F64 | None
    R_next: F64 | None


def _flight_steps(
    flight: FlightLog, name: str, imu_per_step: int, need_truth: bool
) -> _FlightSteps:
    if flight.control is None:
        raise LogError(f"no {TOPIC_CONTROL} topic: the replay needs the applied control", name)
    if flight.estimate is None and flight.ground_truth is None:
        raise LogError("neither an onboard estimate nor ground truth to start from", name)
    if need_truth and flight.ground_truth is None:
        raise LogError(f"no {TOPIC_GROUND_TRUTH}: imu_plus is supervised on ground truth", name)
    t_imu, t_c = flight.imu.t_ns, flight.control.t_ns
    imu = np.concatenate((flight.imu.gyro_rad_s, flight.imu.accel_m_s2), -1)
    dt_imu = float(np.median(np.diff(t_imu))) if len(t_imu) > 1 else 5e6
    tol = int(dt_imu / 2)
    i0 = np.searchsorted(t_imu, t_c[:-1], side="right")
    i1 = np.searchsorted(t_imu, t_c[1:], side="right")
    ok = (i1 - i0) == imu_per_step
    est_src = flight.estimate if flight.estimate is not None else flight.ground_truth
    assert est_src is not None
    ke, oke = _match(est_src.t_ns, t_c, tol)
    ok &= oke[:-1] & oke[1:]
    gt = flight.ground_truth
    if gt is not None:
        kg, okg = _match(gt.t_ns, t_c, tol)
        ok &= okg[:-1] & okg[1:]
    steps = np.nonzero(ok)[0]
    est = _state12(est_src, ke)
    out_truth = out_R = None
    if gt is not None:
        truth = _state12(gt, kg)
        q = torch.from_numpy(gt.quat_wxyz[kg])
        R = quat_to_matrix(q / q.norm(dim=-1, keepdim=True)).numpy()
        out_truth, out_R = truth, R
    return _FlightSteps(
        imu=imu,
        sample_index=i0[steps, None] + np.arange(imu_per_step),
        steps=steps,
        control=np.concatenate((flight.control.force_n[:, 2:3], flight.control.torque_nm), -1)[
            steps
        ],
        est=est[steps],
        est_next=est[steps + 1],
        truth=None if out_truth is None else out_truth[steps],
        truth_next=None if out_truth is None else out_truth[steps + 1],
        R=None if out_R is None else out_R[steps],
        R_next=None if out_R is None else out_R[steps + 1],
    )


def build_steps(
    flights: Sequence[FlightLog],
    names: Sequence[str],
    *,
    imu_per_step: int | None = None,
    need_truth: bool = False,
) -> StepData:
    """Stack every usable step of ``flights``.

    Args:
        flights: the logs (each needs /imu and /control; /estimate or /ground_truth).
        names: one name per flight (for error messages and outputs).
        imu_per_step: IMU samples per control period (None: from the first flight's rates).
        need_truth: require /ground_truth in every flight (imu_plus).

    Raises:
        LogError: no flights, a flight without /control, without ground truth when needed,
            or no usable step at all.
    """
    if not flights:
        raise LogError("no flight logs to train on")
    f0 = flights[0]
    if f0.control is None:
        raise LogError(f"no {TOPIC_CONTROL} topic: the replay needs the applied control", names[0])
    dt_ctrl = float(np.median(np.diff(f0.control.t_ns))) * 1e-9
    dt_imu = float(np.median(np.diff(f0.imu.t_ns))) * 1e-9
    n_per = imu_per_step or round(dt_ctrl / dt_imu)
    parts = [_flight_steps(f, n, n_per, need_truth) for f, n in zip(flights, names, strict=True)]
    if sum(len(p.steps) for p in parts) == 0:
        raise LogError(f"no control step with {n_per} IMU samples in its period", names[0])
    has_truth = all(p.truth is not None for p in parts)
    n_max = max(len(p.imu) for p in parts)
    imu = np.zeros((len(parts), n_max, 6))
    for i, p in enumerate(parts):
        imu[i, : len(p.imu)] = p.imu

    def cat(attr: str) -> Tensor:
        return torch.from_numpy(np.concatenate([getattr(p, attr) for p in parts], 0))

    return StepData(
        imu=torch.from_numpy(imu),
        imu_len=torch.tensor([len(p.imu) for p in parts]),
        dt_imu_s=dt_imu,
        dt_ctrl_s=dt_ctrl,
        flight=torch.from_numpy(
            np.concatenate([np.full(len(p.steps), i) for i, p in enumerate(parts)])
        ).long(),
        step=cat("steps").long(),
        sample_index=cat("sample_index").long(),
        control=cat("control"),
        estimate=cat("est"),
        estimate_next=cat("est_next"),
        truth=cat("truth") if has_truth else None,
        truth_next=cat("truth_next") if has_truth else None,
        truth_R=cat("R") if has_truth else None,
        truth_R_next=cat("R_next") if has_truth else None,
        names=tuple(names),
        vehicles=tuple(_vehicle_of(f.metadata) for f in flights),
    )


def load_steps(folder: Path, *, need_truth: bool = False) -> StepData:
    """Read every flight under ``folder`` (recursively one level: ``folder/<flight>`` or
    ``folder/<split>/<flight>``) and stack their steps.

    Raises:
        LogError: no logs found; a log without /imu or /control; no ground truth if needed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise LogError("no flight logs: not a folder", folder)
    try:
        paths = find_flights(folder)
    except LogError:
        paths = []
    if not paths:
        raise LogError("no flight logs found (sub-folders with metadata.yaml)", folder)
    logs = [read_flight(p, require=(TOPIC_IMU, TOPIC_CONTROL)) for p in paths]
    return build_steps(logs, [p.name for p in paths], need_truth=need_truth)


__all__ = ["StepData", "build_steps", "load_steps"]
