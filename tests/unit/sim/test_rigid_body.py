"""Truth physics: equilibria, free fall, torque-free rotation invariants, Euler-model agreement."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.rotation import euler_to_quat, quat_to_euler, quat_to_matrix
from impc.dynamics.state import GRAVITY_M_S2
from impc.sim.rigid_body import STATE_SIZE, step_span

G = GRAVITY_M_S2


def _run(
    state: np.ndarray,
    u: np.ndarray,
    n_steps: int,
    J: np.ndarray,
    mass: float = 1.5,
    drag_gain: float = 0.0,
    wind: tuple[float, float, float] = (0.0, 0.0, 0.0),
    window_s: tuple[float, float] = (0.0, 1e9),
    still_air_drag: bool = True,
    dt: float = 1e-3,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate one flight n_steps (multiple of 5) and return recorded state/force/wrench."""
    B = state.shape[0]
    n_rec = n_steps // 5
    rec_s = np.empty((B, n_rec, STATE_SIZE))
    rec_f = np.empty((B, n_rec, 3))
    rec_d = np.empty((B, n_rec, 6))
    step_span(
        state, np.tile(u, (B, 1)), 0, n_steps, dt, mass, J, np.linalg.inv(J), G, drag_gain,
        np.array([0.0, 0.0, 0.05]), np.tile(wind, (B, 1)), np.tile(window_s, (B, 1)),
        still_air_drag, np.zeros((B, n_steps, 4)), np.zeros((B, n_steps, 3)),
        np.ones(B, dtype=np.bool_), 5, rec_s, rec_f, rec_d,
    )  # fmt: skip
    return rec_s, rec_f, rec_d


def _hover_state() -> np.ndarray:
    s = np.zeros((1, STATE_SIZE))
    s[0, 2] = 10.0
    s[0, 6] = 1.0
    return s


IRIS_J = np.diag([0.029125, 0.029125, 0.055225])


def test_hover_holds_to_1e9_for_one_second() -> None:
    s = _hover_state()
    rec, force, _ = _run(s, np.array([1.5 * G, 0.0, 0.0, 0.0]), 1000, IRIS_J)
    start = _hover_state()
    assert np.abs(rec[0] - start[0]).max() < 1e-9
    assert np.abs(force[0] - [0.0, 0.0, G]).max() < 1e-9  # accelerometer reads +g up


def test_free_fall_accelerates_at_g() -> None:
    s = _hover_state()
    rec, force, _ = _run(s, np.zeros(4), 1000, IRIS_J)
    assert rec[0, -1, 5] == pytest.approx(-G, rel=1e-12)  # v_z after 1 s
    assert rec[0, -1, 2] == pytest.approx(10.0 - 0.5 * G, rel=1e-12)
    assert np.abs(force[0]).max() < 1e-12  # free fall: zero specific force


def test_torque_free_body_conserves_momentum_and_energy_through_the_flip() -> None:
    J = np.diag([0.02, 0.03, 0.05])
    s = _hover_state()
    s[0, 10:13] = [1e-3, 6.0, 1e-3]  # spin about the intermediate axis: it flips
    L0 = quat_to_matrix(torch.tensor(s[0, 6:10])).numpy() @ (J @ s[0, 10:13])
    E0 = 0.5 * s[0, 10:13] @ J @ s[0, 10:13]
    rec, _, _ = _run(s, np.array([1.5 * G, 0.0, 0.0, 0.0]), 10_000, J)
    w = rec[0, :, 10:13]
    R = quat_to_matrix(torch.tensor(rec[0, :, 6:10])).numpy()
    L = np.einsum("nij,nj->ni", R, w @ J)
    E = 0.5 * np.einsum("ni,ij,nj->n", w, J, w)
    assert np.abs(L - L0).max() / np.linalg.norm(L0) < 1e-6
    assert np.abs(E - E0).max() / E0 < 1e-6
    assert w[:, 1].min() < -5.0  # the intermediate-axis (Dzhanibekov) flip happened


def test_euler_model_agrees_with_so3_truth_for_small_angles() -> None:
    euler0 = torch.tensor([0.05, -0.04, 0.1], dtype=torch.float64)
    s = _hover_state()
    s[0, 6:10] = euler_to_quat(euler0).numpy()
    u = np.array([1.5 * G + 0.3, 0.002, -0.001, 0.0005])
    rec, _, _ = _run(s, u, 500, IRIS_J)
    x = torch.zeros(12, dtype=torch.float64)
    x[2] = 10.0
    x[3:6] = euler0
    m, J = torch.tensor(1.5, dtype=torch.float64), torch.tensor(IRIS_J)
    ut = torch.tensor(u)
    for _ in range(500):
        x = rk4_step(x, ut, m, J, 1e-3)
    euler_truth = quat_to_euler(torch.tensor(rec[0, -1, 6:10]))
    assert torch.allclose(euler_truth, x[3:6], atol=1e-9)
    assert np.allclose(rec[0, -1, 0:3], x[0:3].numpy(), atol=1e-9)
    assert np.allclose(rec[0, -1, 10:13], x[9:12].numpy(), atol=1e-9)


def test_wind_force_and_torque_follow_the_drag_equation() -> None:
    s = _hover_state()
    gain = 0.5 * 1.0 * 1.225 * 0.05
    wind = (-12.0, 0.0, 0.0)
    _, force, dist = _run(s, np.array([1.5 * G, 0.0, 0.0, 0.0]), 5, IRIS_J, drag_gain=gain,
                          wind=wind)  # fmt: skip
    v_rel = np.array(wind) - s[0, 3:6]
    F = gain * np.linalg.norm(v_rel) * v_rel
    R = quat_to_matrix(torch.tensor(s[0, 6:10])).numpy()
    assert np.allclose(dist[0, -1, 0:3], F, rtol=1e-12)
    assert np.allclose(dist[0, -1, 3:6], np.cross([0.0, 0.0, 0.05], R.T @ F), rtol=1e-12)
    # F = ½ C_d ρ A V² at V ≈ 12 m/s (the vehicle has picked up a little speed in 5 ms).
    assert np.linalg.norm(dist[0, -1, 0:3]) == pytest.approx(0.5 * 1.225 * 0.05 * 144.0, rel=1e-2)
    assert dist[0, -1, 0] < 0.0  # pushed downwind
    # The accelerometer feels thrust and drag, not gravity: f_B = (T e3 + Rᵀ F) / m.
    expected_f = (np.array([0.0, 0.0, 1.5 * G]) + R.T @ F) / 1.5
    assert np.allclose(force[0, -1], expected_f, rtol=1e-12)


@pytest.mark.parametrize("still_air", [False, True])
def test_drag_outside_the_gust_window_only_with_still_air_drag(still_air: bool) -> None:
    s = _hover_state()
    s[0, 3] = 2.0  # flying at 2 m/s along x, no wind blowing (empty window)
    gain = 0.5 * 1.0 * 1.225 * 0.08
    rec, _, dist = _run(s, np.array([1.5 * G, 0.0, 0.0, 0.0]), 5, IRIS_J, drag_gain=gain,
                        window_s=(0.0, 0.0), still_air_drag=still_air)  # fmt: skip
    v = rec[0, -1, 3]
    if still_air:
        # the airspeed -v drags the vehicle: F = -gain·v² along x
        assert dist[0, -1, 0] == pytest.approx(-gain * v * v, rel=1e-12)
        assert v == pytest.approx(2.0 - gain * 4.0 / 1.5 * 5e-3, rel=1e-5)
    else:
        assert np.all(dist[0, -1] == 0.0)
        assert v == 2.0


def test_serial_and_parallel_drivers_give_the_same_bits() -> None:
    """step_span runs small batches on one thread and large ones on numba's threads; a
    flight's bytes must not depend on which (noise, wind, drag and a lost flight included)."""
    from impc.sim.rigid_body import _span_parallel, _span_serial

    rng = np.random.default_rng(3)
    B, n = 30, 20
    state = np.zeros((B, STATE_SIZE))
    q = rng.standard_normal((B, 4))
    state[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    state[:, 0:6] = rng.standard_normal((B, 6))
    state[:, 10:13] = 0.5 * rng.standard_normal((B, 3))
    u = np.column_stack((1.5 * G + rng.standard_normal(B), 0.1 * rng.standard_normal((B, 3))))
    alive = np.ones(B, dtype=np.bool_)
    alive[7] = False
    window = np.column_stack((rng.uniform(0.0, 0.01, B), rng.uniform(0.01, 0.03, B)))
    args = (
        0, n, 1e-3, 1.5, IRIS_J, np.linalg.inv(IRIS_J), G, 0.02, np.array([0.0, 0.0, 0.05]),
        5.0 * rng.standard_normal((B, 3)), window, False, 0.1 * rng.standard_normal((B, n, 4)),
        rng.standard_normal((B, n, 3)), alive, 5,
    )  # fmt: skip
    outs = []
    for kernel in (_span_serial, _span_parallel):
        s = state.copy()
        n_rec = n // 5
        rec = (np.empty((B, n_rec, STATE_SIZE)), np.empty((B, n_rec, 3)), np.empty((B, n_rec, 6)))
        kernel((s, u, *args, *rec))
        outs.append((s, *rec))
    for a, b in zip(*outs, strict=True):
        assert a.tobytes() == b.tobytes()
    assert not np.array_equal(outs[0][0], state)  # it moved (the comparison is not vacuous)
    assert np.array_equal(outs[0][0][7], state[7])  # the lost flight is held
