"""Shard jobs every flying stage shares: a batch of flights under IMU+MPC, and the same
batch scored and encoded as rosbag2 + MCAP files where it was flown."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from impc.control.closed_loop import MPCController
from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.io.writer import write_flight
from impc.metrics.attitude import AttitudeMetrics
from impc.metrics.flight import flight_metrics
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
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


@dataclass(frozen=True)
class EncodeBatch:
    """An :class:`MPCBatch` and each flight's log metadata."""

    batch: MPCBatch
    metadata: tuple[dict[str, Any], ...]


@dataclass(frozen=True)
class EncodedFlight:
    """One flown flight: its rosbag2 folder's files (name → bytes), lost flag and metrics."""

    files: dict[str, bytes]
    lost: bool
    metrics: AttitudeMetrics


def fly_encode_batch(job: EncodeBatch) -> list[EncodedFlight]:
    """Fly a batch, score each flight and encode its log (what the driver would write).

    The bytes are :func:`~impc.io.writer.write_flight`'s own (written to a scratch folder
    and read back), so a cluster's driver only stores them.
    """
    res = fly_mpc_batch(job.batch)
    out: list[EncodedFlight] = []
    with tempfile.TemporaryDirectory(prefix="impc-shard-") as tmp:
        for i, meta in enumerate(job.metadata):
            d = Path(tmp) / f"flight_{i}"
            write_flight(d, flight_log(res, i, meta))
            files = {p.name: p.read_bytes() for p in sorted(d.iterdir())}
            out.append(EncodedFlight(files, bool(res.lost[i]), flight_metrics(res, i)))
    return out


__all__ = ["EncodeBatch", "EncodedFlight", "MPCBatch", "fly_encode_batch", "fly_mpc_batch"]
