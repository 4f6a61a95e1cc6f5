"""``MPC.forward`` re-solves its packed hover problem to the bit of rebuilding it."""

from __future__ import annotations

import math

import pytest
import torch
from torch import Tensor

from impc.control.ilqr.numba_backend import PARALLEL_MIN_BATCH
from impc.control.mpc import MPC, MPCConfig, MPCSolution
from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.vehicle import VehicleParams

F64 = torch.float64
VEH = VehicleParams()
MASS = torch.tensor(VEH.mass_kg, dtype=F64)
INERTIA = torch.tensor(VEH.inertia_kgm2, dtype=F64)


def _start(B: int) -> Tensor:
    x = torch.zeros(B, 12, dtype=F64)
    x[:, 0] = torch.arange(B, dtype=F64)  # distinct held positions
    x[:, 3:6] = math.radians(15.0) * torch.linspace(1.0, -1.0, B, dtype=F64).unsqueeze(-1)
    return x


def _rebuilt(mpc: MPC, x: Tensor, m: Tensor, J: Tensor) -> MPCSolution:
    """The call with the problem rebuilt (an explicit default Q takes the general path)."""
    result: MPCSolution = mpc(x, m, J, Q=mpc.config.weights.stage_matrix(F64))
    return result


def _assert_same(a: MPCSolution, b: MPCSolution) -> None:
    for name in ("x", "u", "rotor_thrust_n", "cost", "converged"):
        torch.testing.assert_close(getattr(a, name), getattr(b, name), rtol=0, atol=0, msg=name)
    assert a.iterations == b.iterations


class _CountPrepare:
    def __init__(self, mpc: MPC, monkeypatch: pytest.MonkeyPatch) -> None:
        self.calls, prepare = 0, mpc.prepare

        def counted(*args: object, **kwargs: object) -> object:
            self.calls += 1
            return prepare(*args, **kwargs)  # type: ignore[arg-type]

        monkeypatch.setattr(mpc, "prepare", counted)


@pytest.mark.parametrize("batch", [1, PARALLEL_MIN_BATCH])
def test_a_closed_loop_equals_rebuilding_every_call(
    batch: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    cfg = MPCConfig()
    fast, ref = MPC(VEH, cfg), MPC(VEH, cfg)
    spy = _CountPrepare(fast, monkeypatch)
    x = _start(batch)
    with torch.no_grad():
        for _ in range(15):
            a, b = fast(x, MASS, INERTIA), _rebuilt(ref, x, MASS, INERTIA)
            _assert_same(a, b)
            x = rk4_step(x, a.first_action, MASS, INERTIA, cfg.dt_s)
    assert spy.calls == 1  # packed once, then only the state was written
    assert float(x[:, 3:6].abs().max()) < math.radians(10.0)  # it flew toward hover


def test_a_new_mass_inertia_or_batch_repacks(monkeypatch: pytest.MonkeyPatch) -> None:
    fast, ref = MPC(VEH), MPC(VEH)
    spy = _CountPrepare(fast, monkeypatch)
    heavier, stiffer = MASS * 1.2, INERTIA * 1.3
    calls = [
        (2, MASS, INERTIA), (2, heavier, INERTIA), (2, heavier, stiffer), (1, heavier, stiffer),
        (1, heavier, stiffer), (2, MASS.expand(2).clone(), INERTIA),
    ]  # fmt: skip
    with torch.no_grad():
        for B, m, J in calls:
            _assert_same(fast(_start(B), m, J), _rebuilt(ref, _start(B), m, J))
    assert spy.calls == 5  # every call but the repeated one rebuilt its problem


def test_a_call_between_of_another_kind_keeps_the_warm_start_rule() -> None:
    """A rebuilt call of another batch size in between leaves a warm start of that size:
    the next packed call must start cold, as rebuilding does."""
    fast, ref = MPC(VEH), MPC(VEH)
    with torch.no_grad():
        for mpc in (fast, ref):
            _rebuilt(mpc, _start(2), MASS, INERTIA)
        _assert_same(fast(_start(2), MASS, INERTIA), _rebuilt(ref, _start(2), MASS, INERTIA))
        _rebuilt(fast, _start(1), MASS, INERTIA)
        _rebuilt(ref, _start(1), MASS, INERTIA)
        _assert_same(fast(_start(2), MASS, INERTIA), _rebuilt(ref, _start(2), MASS, INERTIA))


def test_a_gradient_call_is_rebuilt_and_differentiable(monkeypatch: pytest.MonkeyPatch) -> None:
    mpc = MPC(VEH)
    with torch.no_grad():
        mpc(_start(1), MASS, INERTIA)
    spy = _CountPrepare(mpc, monkeypatch)
    m = MASS.clone().requires_grad_(True)
    mpc(_start(1), m, INERTIA).x[:, 1].square().sum().backward()
    assert spy.calls == 1
    assert m.grad is not None
    assert float(m.grad.abs()) > 0.0


def test_a_non_finite_state_is_refused_on_the_packed_path() -> None:
    mpc = MPC(VEH)
    x = _start(1)
    with torch.no_grad():
        mpc(x, MASS, INERTIA)
        mpc(x, MASS, INERTIA)
        x[0, 4] = float("nan")
        with pytest.raises(ValueError, match="x_init: contains non-finite values"):
            mpc(x, MASS, INERTIA)
