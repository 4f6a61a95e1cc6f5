"""The twin's open-loop replay (issue 15, "real logs, held out"): the attitude integration
against the closed form and scipy, and on the known-truth flight the twin's held-out replay
error at 0.25 s below the nominal model's and the one-step fit's."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from impc.errors import LogError
from impc.io.reader import read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_IMU
from impc.reallog.config import EffectivenessConfig
from impc.reallog.effectiveness import fit_gains, steps_from_log
from impc.reallog.twin.attitude import angle_error_deg, attitude_at, integrate_body_rate
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.data import fit_data
from impc.reallog.twin.fit import Fit, windows
from impc.reallog.twin.geometry import normalised_allocation, vehicle_geometry
from impc.reallog.twin.replay import fit_for_replay, rate_rmse, replay_rates
from impc.reallog.twin.replay_figure import ReplayPanel, replay_figure


def _wxyz(r: Rotation) -> np.ndarray:
    return np.asarray(r.as_quat())[..., [3, 0, 1, 2]]


def test_constant_rate_integrates_to_the_closed_form() -> None:
    q0 = Rotation.from_euler("ZYX", [[30.0, -10.0, 5.0], [-120.0, 40.0, 70.0]], degrees=True)
    omega = np.array([[0.3, -0.2, 0.5], [-1.5, 2.0, 0.7]])  # rad/s, body
    t = np.cumsum(np.full((2, 201), 0.005), 1) - 0.005  # 1 s, 200 intervals
    w = np.repeat(omega[:, None, :], t.shape[1], 1)
    got = integrate_body_rate(_wxyz(q0), w, t)
    want = q0 * Rotation.from_rotvec(omega * 1.0)  # body frame: q0 ⊗ exp(ω T)
    assert angle_error_deg(got, _wxyz(want)).max() < 1e-9
    # the error angle is the angle: 10° about an arbitrary axis
    tilt = Rotation.from_rotvec(np.radians(10.0) * np.array([0.6, 0.0, 0.8]))
    err = angle_error_deg(_wxyz(q0), _wxyz(q0 * tilt))
    assert err == pytest.approx([10.0, 10.0], abs=1e-9)


def test_logged_attitude_is_slerped() -> None:
    t = np.array([0.0, 1.0])
    q = np.array([[1.0, 0.0, 0.0, 0.0], _wxyz(Rotation.from_euler("z", 90.0, degrees=True))])
    mid = attitude_at(t, q, np.array([0.25, 0.5]))
    yaw = Rotation.from_quat(mid[:, [1, 2, 3, 0]]).as_euler("ZYX", degrees=True)[:, 0]
    assert yaw == pytest.approx([22.5, 45.0], abs=1e-9)


def _no_lag(gain: np.ndarray, offset: np.ndarray) -> Fit:
    return Fit(0.0, 0.0, 0.0, gain, offset, 0.0, np.zeros(4))


@pytest.fixture(scope="module")
def replayed(truth_flight: dict[str, Any]) -> dict[str, Any]:
    where: Path = truth_flight["flight"]
    flight = read_flight(where, require=(TOPIC_IMU, TOPIC_CONTROL))
    cfg = TwinConfig(bootstrap={"replicates": 0}, select_horizon_s=0.25)  # the selection on
    alloc = normalised_allocation(vehicle_geometry(truth_flight["vehicle"], "truth"))
    data, used = fit_data(flight, cfg, where, alloc)
    split = round(0.8 * len(data.rows))
    rate = used["imu_rate_hz"]
    twin, reps, chosen = fit_for_replay(replace(data, rows=data.rows[:split]), cfg, False, rate)
    g = fit_gains(steps_from_log(flight), EffectivenessConfig())
    ka, kb = windows(data.rows[split:], round(0.25 * rate))
    nominal = np.array(EffectivenessConfig().initial_torque_gain_rad_s2)
    rmse = {
        "hold": rate_rmse(data, cfg, _no_lag(np.zeros(3), np.zeros(3)), False, ka, kb),
        "nominal": rate_rmse(data, cfg, _no_lag(nominal, np.zeros(3)), False, ka, kb),
        "one_step": rate_rmse(data, cfg, _no_lag(g.torque, g.torque_offset), False, ka, kb),
        "twin": rate_rmse(data, cfg, twin, bool(chosen["linear"]), ka, kb),
    }
    return {"rmse": rmse, "twin": twin, "chosen": chosen, "reps": reps, "data": data,
            "cfg": cfg, "ka": ka, "n": len(ka)}  # fmt: skip


def test_twin_replay_beats_nominal_and_one_step_at_0_25_s(replayed: dict[str, Any]) -> None:
    e = replayed["rmse"]
    assert replayed["n"] >= 5
    assert e["twin"] < e["one_step"], e
    assert e["twin"] < e["nominal"], e
    assert e["twin"] < 0.1 * e["one_step"], e  # measured 0.011 vs 0.62 rad/s (hold 1.09)
    assert abs(replayed["twin"].delay_s - 0.008) < 0.2 * 0.008
    assert abs(replayed["twin"].tau_s - 0.015) < 0.2 * 0.015


def test_selection_reports_its_candidates(replayed: dict[str, Any]) -> None:
    chosen = replayed["chosen"]
    cands = chosen["candidates"]
    assert [c["linear"] for c in cands] == [False] * len(cands)  # setpoints at the IMU rate
    best = min(cands, key=lambda c: c["validation_rate_rmse_rad_s"])
    assert chosen["window_imu_intervals"] == best["window_imu_intervals"]
    assert len({c["window_imu_intervals"] for c in cands}) == len(cands) >= 3
    assert replayed["reps"] == []


def test_replayed_rates_start_at_the_gyro_and_end_at_the_prediction(
    replayed: dict[str, Any], tmp_path: Path
) -> None:
    data, cfg, twin, ka = replayed["data"], replayed["cfg"], replayed["twin"], replayed["ka"]
    w = replay_rates(data, cfg, twin, False, ka[:3], 10)
    assert w.shape == (3, 11, 3)
    np.testing.assert_array_equal(w[:, 0], data.gyro_rad_s[ka[:3]])
    one = rate_rmse(data, cfg, twin, False, ka[:1], ka[:1] + 10)
    assert np.sqrt(((data.gyro_rad_s[ka[0] + 10] - w[0, -1]) ** 2).sum()) == pytest.approx(one)
    t = data.t_imu_s[ka[:3, None] + np.arange(11)]
    span = slice(ka[0], ka[2] + 11)
    panel = ReplayPanel("truth", data.t_imu_s[span], data.gyro_rad_s[span], {"twin": (t, w)})
    replay_figure([panel], tmp_path / "a.png")
    replay_figure([panel], tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert (tmp_path / "a.png").stat().st_size > 10_000


def test_selection_off_and_too_short_a_validation_part(replayed: dict[str, Any]) -> None:
    data, cfg, twin = replayed["data"], replayed["cfg"], replayed["twin"]
    head = replace(data, rows=data.rows[: round(0.8 * len(data.rows))])
    off = cfg.model_copy(update={"select_horizon_s": 0.0})
    point, _, info = fit_for_replay(head, off, False, 250.0)
    assert info["window_imu_intervals"] == 1
    assert info["linear"] is False
    assert point.delay_s == pytest.approx(twin.delay_s, abs=1e-12)  # the chosen one: 1 interval
    np.testing.assert_allclose(point.torque_gain_rad_s2, twin.torque_gain_rad_s2, rtol=1e-12)
    long = cfg.model_copy(update={"select_horizon_s": 100.0})
    with pytest.raises(LogError, match="shorter than select_horizon_s = 100 s"):
        fit_for_replay(head, long, False, 250.0)
