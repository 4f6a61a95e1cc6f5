"""Logs with too little for a twin: one-line LogError naming the file, nothing written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impc.errors import LogError
from impc.io.flight import FlightLog, ImuSeries, WrenchSeries
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.identify import identify, write_twin


def _flight(
    duration_s: float = 8.0, imu_hz: float = 250.0, thrust: float = 0.5, control: bool = True,
    metadata: dict[str, object] | None = None,
) -> FlightLog:  # fmt: skip
    rng = np.random.default_rng(0)
    t = np.arange(1, int(duration_s * imu_hz) + 1, dtype=np.int64) * round(1e9 / imu_hz)
    n = len(t)
    accel = np.tile([0.0, 0.0, 9.8], (n, 1)) + 0.01 * rng.standard_normal((n, 3))
    imu = ImuSeries(t, 0.01 * rng.standard_normal((n, 3)), accel)
    tc = np.arange(0, int(duration_s * 50), dtype=np.int64) * 20_000_000 + t[0]
    m = len(tc)
    force = np.zeros((m, 3))
    force[:, 2] = thrust
    ctrl = WrenchSeries(tc, force, 0.05 * rng.standard_normal((m, 3))) if control else None
    return FlightLog(imu=imu, metadata=metadata or {}, control=ctrl)


@pytest.mark.parametrize(
    ("flight", "words"),
    [
        (_flight(control=False), "no thrust/torque setpoints"),
        (_flight(imu_hz=50.0), "IMU at 50.0 Hz, below the 100 Hz"),
        (_flight(thrust=0.05), "never airborne (thrust setpoint > 0.15"),
        (
            _flight(
                metadata={"ingest": {"t0_ns": 4_000_000, "segment": {"in_air_intervals_s": []}}}
            ),
            "never airborne (the ingest's in-air intervals",
        ),
        (_flight(duration_s=4.0), "only 3.78 s usable airborne data (4.00 s airborne"),
    ],
)
def test_too_little_is_one_line_and_writes_nothing(
    flight: FlightLog, words: str, tmp_path: Path
) -> None:
    where, out = tmp_path / "datasets" / "real" / "thin", tmp_path / "twin" / "thin"
    with pytest.raises(LogError) as err:
        write_twin(out, *identify(flight, TwinConfig(), where, "thin"))
    msg = str(err.value)
    assert msg.startswith(f"{where}: ")
    assert words in msg
    assert "\n" not in msg
    assert not out.exists()
    assert not out.parent.exists()


def test_thrust_that_cannot_hover_is_refused(tmp_path: Path) -> None:
    """Specific force 5 m/s² at a 0.6 setpoint: g_T = 8.3 m/s² < g, full throttle would not
    lift the vehicle."""
    flight = _flight(thrust=0.6)
    flight.imu.accel_m_s2[:, 2] = 5.0
    with pytest.raises(LogError, match="full throttle would not hover"):
        identify(flight, TwinConfig(bootstrap={"replicates": 0}), tmp_path, "x")


def test_torque_that_explains_nothing_is_not_identified(tmp_path: Path) -> None:
    """Rates that move against the torque setpoint: that axis is not identified, said so,
    and the twin takes the geometry vehicle's (the Iris's) inertia scaled to the mass."""
    flight = _flight(duration_s=12.0)
    assert flight.control is not None
    flight.control.torque_nm[:, 1] = np.where(np.arange(len(flight.control.t_ns)) % 50 < 25,
                                              0.2, -0.2)  # fmt: skip
    t = flight.imu.t_ns * 1e-9
    flight.imu.gyro_rad_s[:, 1] = -0.5 * np.where((t % 1.0) < 0.5, t % 1.0, 1.0 - t % 1.0)
    cfg = TwinConfig(mass_kg=3.0, bootstrap={"replicates": 0})
    twin, rep = identify(flight, cfg, tmp_path, "x")
    assert rep["quantities"]["torque_effectiveness_y_rad_s2"]["value"] < 0
    assert rep["quantities"]["inertia_yy_kgm2"]["identified"] is False
    assert twin.airframe.inertia_kgm2[1][1] == pytest.approx(0.029125 * 3.0 / 1.5)
    why = [n["why"] for n in rep["not_identified"] if n["quantity"] == "inertia_yy_kgm2"]
    assert len(why) == 1
    assert "does not explain the rate change" in why[0]
