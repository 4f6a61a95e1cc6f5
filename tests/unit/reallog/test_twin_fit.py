"""The twin fit's pieces: PX4's normalised allocation, the log geometry, and the delay and
lag fit cross-checked against scipy's linear simulation (``scipy.signal.lsim``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lsim

from impc.dynamics.vehicle import VehicleParams
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.fit import FitData, block_sums, fit_twin
from impc.reallog.twin.geometry import (
    log_geometry,
    normalised_allocation,
    vehicle_geometry,
    wrench_per_unit,
)

SQUARE = VehicleParams(arm_length_m=0.2, arm_angle_rad=math.pi / 4, yaw_moment_coeff_m=0.05)


def test_square_x_allocation_is_px4_quad_x_table() -> None:
    """PX4's quad-X mixer table: roll and pitch ±0.707107, yaw ±1, thrust 1 per motor."""
    P = normalised_allocation(vehicle_geometry(SQUARE, "square"))
    np.testing.assert_allclose(np.abs(P), [[1.0, 0.707107, 0.707107, 1.0]] * 4, atol=1e-6)
    # FLU: rotor 0 front-right raises roll (+τx needs the right side up), CCW lowers yaw
    assert P[0, 1] < 0
    assert P[0, 3] < 0
    assert P[2, 1] > 0


def test_wrench_per_unit_is_the_rotors_lever() -> None:
    D = wrench_per_unit(vehicle_geometry(SQUARE, "square"))
    lever = 0.2 * math.sin(math.pi / 4)
    np.testing.assert_allclose(np.diag(D), [4.0, 4 * lever * 0.707107, 4 * lever * 0.707107,
                                            4 * 0.05], rtol=1e-6)  # fmt: skip
    np.testing.assert_allclose(D - np.diag(np.diag(D)), 0.0, atol=1e-12)


def test_log_geometry_scales_ca_rotor_positions() -> None:
    """The real flight's CA_ROTOR parameters (positions ±1, KM ±0.05) at a 0.2 m arm are
    the square X."""
    params = {"CA_ROTOR_COUNT": 4}
    for i, (px, py, km) in enumerate([(1, 1, 0.05), (-1, -1, 0.05), (1, -1, -0.05),
                                      (-1, 1, -0.05)]):  # fmt: skip
        params |= {f"CA_ROTOR{i}_PX": px, f"CA_ROTOR{i}_PY": py, f"CA_ROTOR{i}_KM": km}
    geo = log_geometry(params, 0.2)
    assert geo is not None
    want = vehicle_geometry(SQUARE, "square")
    np.testing.assert_allclose(geo.xy_m, want.xy_m, atol=1e-12)
    np.testing.assert_allclose(geo.yaw_coeff_m, want.yaw_coeff_m, atol=1e-12)
    assert log_geometry({"CA_ROTOR_COUNT": 4}, 0.2) is None  # positions missing


def _lsim_data() -> FitData:
    """Commands at 100 Hz, delayed 12.3 ms, lagged by τ = 21 ms (scipy's lsim on 0.1 ms), rate
    gains (40, 60, 15) and thrust gain 20."""
    rng = np.random.default_rng(5)
    t_ctrl = np.arange(0.0, 8.0, 0.01)
    u = np.column_stack((0.5 + 0.1 * rng.uniform(-1, 1, len(t_ctrl)),
                         0.2 * rng.uniform(-1, 1, (len(t_ctrl), 3))))  # fmt: skip
    t_fine = np.arange(0.0, 8.0, 1e-4)
    idx = np.clip(np.searchsorted(t_ctrl, t_fine - 0.0123, side="right") - 1, 0, None)
    held = np.where((t_fine >= 0.0123)[:, None], u[idx], u[0])
    lag = ([[-1 / 0.021]], [[1 / 0.021]], [[1.0]], [[0.0]])  # ȧ = (u − a)/τ, a(0) = u(0)
    a = np.column_stack([lsim(lag, held[:, c], t_fine, X0=[u[0, c]])[1] for c in range(4)])
    gains = np.array([20.0, 40.0, 60.0, 15.0])
    omega = np.cumsum(a[:, 1:] * gains[1:], 0) * 1e-4
    t_imu = np.arange(0.0, 7.996, 0.004)
    k = np.round(t_imu / 1e-4).astype(np.int64)
    return FitData(t_imu, omega[k], gains[0] * a[k, 0], t_ctrl, u,
                   np.arange(100, len(t_imu) - 1, dtype=np.int64))  # fmt: skip


def test_fit_recovers_a_non_integer_delay_and_lag_of_lsim() -> None:
    """The fit finds the delay, lag and gains :func:`_lsim_data` simulated."""
    gains = np.array([20.0, 40.0, 60.0, 15.0])
    fit, _ = fit_twin(_lsim_data(), TwinConfig(bootstrap={"replicates": 0}, grid_dt_s=2.5e-4))
    assert fit.delay_s == pytest.approx(0.0123, abs=3e-4)
    assert fit.tau_s == pytest.approx(0.021, rel=0.03)
    assert fit.thrust_gain_m_s2 == pytest.approx(20.0, rel=5e-3)
    np.testing.assert_allclose(fit.torque_gain_rad_s2, gains[1:], rtol=5e-3)


def test_the_bootstrap_reuses_each_points_regressors_and_gives_the_same_fits(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Replicates reweight blocks, not regressors: each (δ, τ) is computed once, and the
    point fit and every replicate are the bits of recomputing at every evaluation."""
    import impc.reallog.twin.fit as fit_mod

    data = _lsim_data()
    cfg = TwinConfig(bootstrap={"replicates": 6}, grid_dt_s=1e-3, coarse_points=4)
    seen: list[tuple[float, float]] = []
    regressors = fit_mod._Problem.regressors

    def counted(self: object, delay_s: float, tau_s: float) -> tuple[object, object]:
        seen.append((delay_s, tau_s))
        return regressors(self, delay_s, tau_s)  # type: ignore[arg-type]

    monkeypatch.setattr(fit_mod._Problem, "regressors", counted)
    point, reps = fit_twin(data, cfg)
    assert len(seen) == len(set(seen))  # once per distinct point
    solves = len(seen)
    monkeypatch.setattr(fit_mod._Problem, "block_stats", fit_mod._Problem._block_stats)
    seen.clear()
    point0, reps0 = fit_twin(data, cfg)  # every evaluation from scratch
    assert len(seen) > solves  # the replicates do revisit points
    for a, b in zip([point, *reps], [point0, *reps0], strict=True):
        assert (a.delay_s, a.tau_s, a.loss) == (b.delay_s, b.tau_s, b.loss)
        np.testing.assert_array_equal(a.torque_gain_rad_s2, b.torque_gain_rad_s2)
        np.testing.assert_array_equal(a.r2, b.r2)


def test_block_sums_are_np_add_at_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(5000, 4, 2)) * 10.0 ** rng.uniform(-4, 4, size=(5000, 1, 1))
    edges = np.linspace(0, len(a), 8).round().astype(np.int64)
    block_of = np.repeat(np.arange(7), np.diff(edges))
    ref = np.zeros((7, 4, 2))
    np.add.at(ref, block_of, a)
    np.testing.assert_array_equal(block_sums(a, block_of, 7), ref)
