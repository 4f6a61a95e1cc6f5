"""A Ray worker's shard job (fly, score, encode) gives the files the local path writes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.io.writer import write_flight
from impc.metrics.flight import flight_metrics
from impc.scale.jobs import EncodeBatch, MPCBatch, fly_encode_batch, fly_mpc_batch
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.scenario import Scenario

TRUTH = VehicleParams()


def test_encoded_flights_are_the_bytes_write_flight_writes(tmp_path: Path) -> None:
    tilt = Scenario(name="tilt", duration_s=0.3, initial_euler_deg=(20.0, 0.0, 0.0))
    batch = MPCBatch((FlightSpec(tilt, 1), FlightSpec(tilt, 2)), TRUTH.scaled(1.5, 1.5),
                     MPCConfig(horizon=5), TRUTH, SimConfig())  # fmt: skip
    meta = ({"flight_id": "a", "seed": 1}, {"flight_id": "b", "seed": 2})
    encoded = fly_encode_batch(EncodeBatch(batch, meta))
    res = fly_mpc_batch(batch)
    for i, e in enumerate(encoded):
        d = tmp_path / f"f{i}"
        write_flight(d, flight_log(res, i, meta[i]))
        assert e.files == {p.name: p.read_bytes() for p in d.iterdir()}
        assert set(e.files) == {"flight.mcap", "metadata.yaml"}
        np.testing.assert_equal(e.metrics.as_dict(), flight_metrics(res, i).as_dict())
        assert e.lost == bool(res.lost[i])
    assert encoded[0].files["flight.mcap"] != encoded[1].files["flight.mcap"]
