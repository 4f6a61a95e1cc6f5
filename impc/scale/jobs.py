"""Shard jobs every flying stage shares: a batch of flights under IMU+MPC."""

from __future__ import annotations

from dataclasses import dataclass

from impc.control.closed_loop import MPCController
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.simulator import SimResult, fly


@dataclass(frozen=True)
class MPCBatch:
    """One shard: flights of one duration flown together by IMU+MPC believing ``believed``."""

    flights: tuple[FlightSpec, ...]
    believed: VehicleParams
    mpc: MPCConfig
    truth: VehicleParams
    sim: SimConfig


def fly_mpc_batch(job: MPCBatch) -> SimResult:
    """Fly one :class:`MPCBatch` (a fresh controller: no warm start crosses shards)."""
    return fly(list(job.flights), MPCController(job.believed, job.mpc), job.truth, job.sim)


__all__ = ["MPCBatch", "fly_mpc_batch"]
