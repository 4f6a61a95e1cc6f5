"""The AHRS estimators: conventions against ours, equal to their libraries, accuracy, gain 0."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from ahrs.filters import Madgwick, Mahony

from impc.arrays import F64
from impc.control.pd import PDAttitudeController
from impc.dynamics.rotation import euler_to_matrix, quat_to_matrix, so3_exp, so3_log
from impc.dynamics.state import GRAVITY_M_S2
from impc.dynamics.vehicle import VehicleParams
from impc.estimation.ahrs import (
    AhrsConfig,
    Engine,
    FilteredStrapdown,
    FilterKind,
    FusionConfig,
    MadgwickBatch,
    MadgwickConfig,
    MahonyBatch,
    MahonyConfig,
    filter_rotations,
    make_filter,
    matrix_of,
    quat_of,
)
from impc.estimation.strapdown_fast import FastStrapdown
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import load_scenarios
from impc.sim.simulator import SimResult, fly

SCENARIOS = Path(__file__).parents[3] / "pipeline" / "scenarios"
DT_S = 0.005
ZERO_GAIN = AhrsConfig(
    madgwick=MadgwickConfig(beta_rad_s=0.0),
    mahony=MahonyConfig(k_p_1_s=0.0, k_i_1_s2=0.0),
    fusion=FusionConfig(gain=0.0),
)
CASES = [(k, Engine.BATCHED) for k in FilterKind] + [
    (FilterKind.MADGWICK, Engine.LIBRARY),
    (FilterKind.MAHONY, Engine.LIBRARY),
]


def _angle(R_a: F64, R_b: F64) -> F64:
    """(B,) angle of R_aᵀ R_b, rad."""
    return so3_log(torch.from_numpy(np.swapaxes(R_a, -1, -2) @ R_b)).norm(dim=-1).numpy()


def _start_rot() -> F64:
    euler = torch.tensor([[0.2, -0.1, 0.7], [0.0, 0.3, -1.0]], dtype=torch.float64)
    return euler_to_matrix(euler).numpy()


@pytest.mark.parametrize(("kind", "engine"), CASES)
def test_constant_rate_with_gravity_only_accel_is_the_exact_rotation(
    kind: FilterKind, engine: Engine
) -> None:
    """2 s at a constant body rate (0.6 rad/s, yawed start): R_n = R_0 Exp(ω t) within
    1e-5 rad (measured ≤ 2.4e-6: first-order integration, Fusion in float32). A conjugated
    quaternion, a world-frame rate or a NED gravity would be off by ≥ 0.1 rad."""
    R0 = _start_rot()
    w = np.array([[0.3, -0.2, 0.5], [0.1, 0.4, -0.3]])
    est = FilteredStrapdown(kind, R0, np.zeros((2, 3)), np.zeros((2, 3)), AhrsConfig(engine=engine))
    R_true = R0.copy()
    for _ in range(400):
        f = np.einsum("bji,j->bi", R_true, np.array([0.0, 0.0, GRAVITY_M_S2]))  # Rᵀ(−g_W)
        est.update_block(w[:, None], f[:, None], DT_S)
        R_true = R_true @ so3_exp(torch.from_numpy(w * DT_S)).numpy()
    assert _angle(est.R, R_true).max() < 1e-5
    x = est.state12()
    np.testing.assert_array_equal(x[:, 9:12], w)  # the rate is the gyro sample
    assert np.abs(x[:, 6:9]).max() < 1e-3  # hover: velocity stays ≈ 0 (m/s)


@pytest.fixture(scope="module")
def noisy() -> SimResult:
    """Three 1.5 s flights (noise on) flown by a PD controller: tilt and a gust."""
    truth = VehicleParams()
    scs = load_scenarios(SCENARIOS, ["tilt_20", "impulse_10", "step_10"])
    specs = [FlightSpec(sc.model_copy(update={"duration_s": 1.5}), 200 + i) for i, sc in
             enumerate(scs)]  # fmt: skip
    return fly(specs, PDAttitudeController(truth), truth, SimConfig())


def _true_rot(res: SimResult) -> F64:
    return quat_to_matrix(torch.from_numpy(res.gt_state[:, :, 6:10])).numpy()  # (B, n_gt, 3, 3)


def _run(kind: FilterKind, res: SimResult, cfg: AhrsConfig) -> F64:
    """The estimator over a whole recorded flight; attitude after each sample (B, n, 3, 3)."""
    R = _true_rot(res)
    s0 = res.gt_state[:, 0]
    est = FilteredStrapdown(kind, R[:, 0], s0[:, 3:6], s0[:, 0:3], cfg)
    out = []
    for k in range(res.gyro_rad_s.shape[1]):
        est.update_block(res.gyro_rad_s[:, k : k + 1], res.accel_m_s2[:, k : k + 1], DT_S)
        out.append(est.R)
    return np.stack(out, 1)


# Measured RMSE over the three flights (max), rad: Madgwick 0.0124, Mahony 0.0633, Fusion
# 0.0057; the classic strapdown 0.0031. Bounds: about 1.6x the measured maximum.
RMSE_BOUND_RAD = {FilterKind.MADGWICK: 0.02, FilterKind.MAHONY: 0.1, FilterKind.FUSION: 0.01}


@pytest.mark.parametrize("kind", list(FilterKind))
def test_noisy_flight_attitude_rmse_is_bounded(noisy: SimResult, kind: FilterKind) -> None:
    """On 1.5 s noisy flights from the true attitude each filter's attitude RMSE is finite,
    below its bound, and above the classic strapdown's on every flight: a thrusting
    multirotor's accelerometer reads mostly thrust along body z, not gravity, so the
    accelerometer correction pulls the estimate toward level while the vehicle is tilted
    and accelerating (the gyro alone drifts less over 1.5 s)."""
    R_true = _true_rot(noisy)[:, 1:]
    e = _angle(_run(kind, noisy, AhrsConfig()), R_true)
    rmse = np.sqrt((e**2).mean(-1))
    s0 = noisy.gt_state[:, 0]
    classic = FastStrapdown(_true_rot(noisy)[:, 0], s0[:, 3:6], s0[:, 0:3])
    Rc = []
    for k in range(noisy.gyro_rad_s.shape[1]):
        classic.update_block(noisy.gyro_rad_s[:, k : k + 1], noisy.accel_m_s2[:, k : k + 1], DT_S)
        Rc.append(classic.R.copy())
    rmse_classic = np.sqrt((_angle(np.stack(Rc, 1), R_true) ** 2).mean(-1))
    assert np.isfinite(rmse).all()
    assert rmse.max() < RMSE_BOUND_RAD[kind], (rmse, rmse_classic)
    assert (rmse > rmse_classic).all(), (rmse, rmse_classic)


@pytest.mark.parametrize("kind", [FilterKind.MADGWICK, FilterKind.MAHONY])
def test_batched_equals_the_library(noisy: SimResult, kind: FilterKind) -> None:
    """The vectorised update is ahrs 0.4.0's updateIMU, to rounding, on noisy flights."""
    a = _run(kind, noisy, AhrsConfig(engine=Engine.BATCHED))
    b = _run(kind, noisy, AhrsConfig(engine=Engine.LIBRARY))
    assert _angle(a, b).max() < 1e-10


def test_library_reference_is_the_library_itself() -> None:
    """make_filter(engine=library) steps exactly what Madgwick/Mahony.updateIMU return."""
    rng = np.random.default_rng(1)
    q0 = quat_of(_start_rot()[:1])
    gyro, accel = rng.normal(size=(50, 3)), rng.normal(size=(50, 3)) + np.array([0.0, 0.0, 9.8])
    for kind, lib in ((FilterKind.MADGWICK, Madgwick()), (FilterKind.MAHONY, Mahony())):
        filt = make_filter(kind, q0, AhrsConfig(engine=Engine.LIBRARY))
        q = q0[0].copy()
        for k in range(50):
            filt.step(gyro[k : k + 1], accel[k : k + 1], DT_S)
            q = lib.updateIMU(q, gyr=gyro[k], acc=accel[k], dt=DT_S)
            np.testing.assert_array_equal(filt.quaternion[0], q)


def _first_order(q0: F64, gyro: F64, dt_s: float) -> F64:
    """Pure gyro integration, the filters' scheme: q ← (q + ½ q ⊗ (0, ω) dt)/‖·‖ (B, 4)."""
    q = q0.copy()
    for k in range(gyro.shape[1]):
        w = gyro[:, k]
        qw, qx, qy, qz = q.T
        dq = 0.5 * np.stack((-qx * w[:, 0] - qy * w[:, 1] - qz * w[:, 2],
                             qw * w[:, 0] + qy * w[:, 2] - qz * w[:, 1],
                             qw * w[:, 1] - qx * w[:, 2] + qz * w[:, 0],
                             qw * w[:, 2] + qx * w[:, 1] - qy * w[:, 0]), -1)  # fmt: skip
        q = q + dq * dt_s
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return q


ZERO_GAIN_TOL_RAD = [(FilterKind.MADGWICK, 1e-12), (FilterKind.MAHONY, 1e-12),
                     (FilterKind.FUSION, 3e-6)]  # fmt: skip


@pytest.mark.parametrize(("kind", "tol"), ZERO_GAIN_TOL_RAD)
def test_zero_gain_is_pure_gyro_integration(noisy: SimResult, kind: FilterKind, tol: float) -> None:
    """Gain 0: the accelerometer is ignored; the attitude is the first-order gyro integration
    to rounding (Fusion: float32), and within 1e-5 rad of the exact strapdown (the scheme's
    own error, O(ω² dt²) per sample; measured 4.4e-6 rad on the 20° tilt flight)."""
    R0 = _true_rot(noisy)[:, 0]
    q0 = quat_of(R0)
    filt = make_filter(kind, q0, ZERO_GAIN)
    for k in range(noisy.gyro_rad_s.shape[1]):
        filt.step(noisy.gyro_rad_s[:, k], noisy.accel_m_s2[:, k], DT_S)
    ref = matrix_of(_first_order(q0, noisy.gyro_rad_s, DT_S))
    assert _angle(matrix_of(filt.quaternion), ref).max() < tol
    exact = FastStrapdown(R0, np.zeros((3, 3)), np.zeros((3, 3)))
    exact.update_block(noisy.gyro_rad_s, noisy.accel_m_s2, DT_S)
    assert _angle(ref, exact.R).max() < 1e-5


@pytest.mark.parametrize("kind", list(FilterKind))
def test_deterministic_and_batch_independent(noisy: SimResult, kind: FilterKind) -> None:
    """Same inputs, same bytes; a flight estimated in a batch equals the same flight alone."""
    a = _run(kind, noisy, AhrsConfig())
    b = _run(kind, noisy, AhrsConfig())
    assert a.tobytes() == b.tobytes()
    R = _true_rot(noisy)
    s0 = noisy.gt_state[1:2, 0]
    alone = FilteredStrapdown(kind, R[1:2, 0], s0[:, 3:6], s0[:, 0:3])
    alone.update_block(noisy.gyro_rad_s[1:2], noisy.accel_m_s2[1:2], DT_S)
    np.testing.assert_array_equal(alone.R[0], a[1, -1])


def test_real_log_path_equals_the_estimator(noisy: SimResult) -> None:
    """filter_rotations (per-sample periods, one flight) gives the estimator's attitudes."""
    R = _true_rot(noisy)
    n = noisy.gyro_rad_s.shape[1]
    for kind in FilterKind:
        got = filter_rotations(kind, R[0, 0], noisy.gyro_rad_s[0], noisy.accel_m_s2[0],
                               np.full(n, DT_S))  # fmt: skip
        want = _run(kind, noisy, AhrsConfig())[0]
        assert _angle(got, want).max() < 1e-12


def test_bad_shapes_are_errors() -> None:
    R0 = _start_rot()
    with pytest.raises(ValueError, match="R0_wb/v0_w"):
        FilteredStrapdown(FilterKind.MADGWICK, R0, np.zeros((3, 3)), np.zeros((2, 3)))
    est = FilteredStrapdown(FilterKind.MAHONY, R0, np.zeros((2, 3)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="gyro/accel"):
        est.update_block(np.zeros((2, 4, 3)), np.zeros((2, 3, 3)), DT_S)


def test_batched_filters_hold_their_gains() -> None:
    q0 = quat_of(_start_rot())
    assert MadgwickBatch(q0, MadgwickConfig()).beta == 0.033
    m = MahonyBatch(q0, MahonyConfig())
    assert (m.k_p, m.k_i) == (1.0, 0.3)


def test_real_log_rmse_is_the_filter_run_from_the_truth(noisy: SimResult) -> None:
    """train_real's held-out filter RMSE (impc.reallog.attitude.filter_rmse) is the filter
    run from the true attitude before the split, scored against the truth after it."""
    from impc.reallog.attitude import TruthTrack, filter_rmse
    from impc.reallog.steps import ImuTrack

    R = _true_rot(noisy)[0]  # (n_gt, 3, 3); sample k of the IMU is at gt index k + 1
    n = noisy.gyro_rad_s.shape[1]
    imu = np.concatenate((noisy.gyro_rad_s[0], noisy.accel_m_s2[0]), -1)
    track = ImuTrack(noisy.t_imu_ns, torch.from_numpy(imu), torch.full((n,), DT_S))
    split = 200
    tt = TruthTrack(track, torch.from_numpy(R[1:]), torch.ones(n, dtype=torch.bool), split)
    for kind in FilterKind:
        got = filter_rmse(tt, kind, split, n)
        Rf = filter_rotations(kind, R[split], noisy.gyro_rad_s[0, split:],
                              noisy.accel_m_s2[0, split:], np.full(n - split, DT_S))  # fmt: skip
        want = float(np.sqrt((_angle(Rf, R[split + 1 :]) ** 2).mean()))
        # the report's angle is rotation_error's first-order sin θ ≈ θ: rel. error θ²/6
        assert got == pytest.approx(want, rel=2e-5)
        assert 0 < got < RMSE_BOUND_RAD[kind]


def test_the_filters_lose_to_thrust_not_to_their_maths(noisy: SimResult) -> None:
    """The cause of the bounds above, measured: the accelerometer of these flights points
    4.8-9.2 deg RMS (up to 28 deg) away from the true body-frame vertical; fed the true
    gravity direction instead (the filters' model), every filter's RMSE falls to under 0.6x
    its RMSE on the real accelerometer (measured 0.05-0.52x) and under 4e-3 rad."""
    R = _true_rot(noisy)[:, 1:]
    up_b = np.einsum("bkji,j->bki", R, np.array([0.0, 0.0, 1.0]))
    f = noisy.accel_m_s2
    cos = (f * up_b).sum(-1) / np.linalg.norm(f, axis=-1)
    off_deg = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    assert (np.sqrt((off_deg**2).mean(-1)) > 4.0).all()
    gravity = dataclasses.replace(noisy, accel_m_s2=GRAVITY_M_S2 * up_b)
    for kind in FilterKind:
        real = np.sqrt((_angle(_run(kind, noisy, AhrsConfig()), R) ** 2).mean(-1))
        ideal = np.sqrt((_angle(_run(kind, gravity, AhrsConfig()), R) ** 2).mean(-1))
        assert (ideal < 0.6 * real).all(), (kind, ideal, real)
        assert ideal.max() < 4e-3, (kind, ideal)
