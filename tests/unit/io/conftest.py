"""Factory fixtures: tiny synthetic flights with every topic."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from impc.io.flight import FlightLog, ImuSeries, PoseSeries, StateSeries, WrenchSeries

MakeFlight = Callable[..., FlightLog]


def _quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q: np.ndarray = rng.normal(size=(n, 4))
    out: np.ndarray = q / np.linalg.norm(q, axis=1, keepdims=True)
    return out


def _state(rng: np.random.Generator, t_ns: np.ndarray) -> StateSeries:
    n = t_ns.shape[0]
    return StateSeries(
        t_ns=t_ns,
        position_m=rng.normal(size=(n, 3)),
        quat_wxyz=_quats(rng, n),
        velocity_m_s=rng.normal(size=(n, 3)),
        omega_rad_s=rng.normal(size=(n, 3)),
    )


def build_flight(
    n_imu: int = 200, seed: int = 0, t0_ns: int = 1_700_000_000_123_456_789
) -> FlightLog:
    """A flight with all six topics at their nominal rates (200 Hz and 50 Hz)."""
    rng = np.random.default_rng(seed)
    t_fast = t0_ns + np.arange(n_imu, dtype=np.int64) * 5_000_000
    t_slow = t_fast[::4].copy()
    n_slow = t_slow.shape[0]
    a = rng.normal(size=(3, 3))
    return FlightLog(
        imu=ImuSeries(
            t_ns=t_fast,
            gyro_rad_s=rng.normal(size=(n_imu, 3)),
            accel_m_s2=rng.normal(size=(n_imu, 3)) + np.array([0.0, 0.0, 9.81]),
            gyro_cov=a @ a.T * 1e-4,
            accel_cov=np.diag([1e-2, 2e-2, 3e-2]),
        ),
        metadata={
            "seed": seed,
            "scenario": {"name": "step_wind", "wind_m_s": 15.0},
            "vehicle": {"mass_kg": 1.5, "inertia_kg_m2": [0.029125, 0.029125, 0.055225]},
            "software": "impc-pipeline 0.1.0",
        },
        control=WrenchSeries(
            t_ns=t_slow,
            force_n=np.column_stack([np.zeros((n_slow, 2)), rng.uniform(10, 20, n_slow)]),
            torque_nm=rng.normal(size=(n_slow, 3)),
        ),
        estimate=_state(rng, t_slow),
        ground_truth=_state(rng, t_fast.copy()),
        reference=PoseSeries(
            t_ns=t_slow.copy(),
            position_m=rng.normal(size=(n_slow, 3)),
            quat_wxyz=_quats(rng, n_slow),
        ),
        disturbance=WrenchSeries(
            t_ns=t_fast.copy(),
            force_n=rng.normal(size=(n_imu, 3)),
            torque_nm=rng.normal(size=(n_imu, 3)),
        ),
    )


@pytest.fixture
def make_flight() -> MakeFlight:
    """Factory: ``make_flight(n_imu=200, seed=0)`` -> FlightLog with every topic."""
    return build_flight
