"""The replay step on numba kernels against the torch reference ``rk4_step``."""

from __future__ import annotations

import numba
import pytest
import torch

from impc.dynamics.params import RigidBodyParams
from impc.dynamics.quadrotor import rk4_step
from impc.imperative.objectives import replay_prediction
from impc.imperative.replay_numba import CHUNK, replay_step, supports

J_IRIS = ((0.0123, 0.0004, -0.0002), (0.0004, 0.0131, 0.0003), (-0.0002, 0.0003, 0.0237))


def _batch(S: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(S, 12, generator=g, dtype=torch.float64)
    x[:, 3:6] *= 0.4  # attitudes well inside the Euler singularity
    x[:, 9:12] *= 2.0  # rad/s
    u = torch.randn(S, 4, generator=g, dtype=torch.float64) * 0.05
    u[:, 0] += 15.0  # N, about hover
    return x, u


def _loss(pred: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    return (weight * pred).sum() + 0.5 * (pred[:, 3:6] ** 2).sum()  # λ varies with the state


def test_values_and_theta_gradients_match_torch() -> None:
    S = 3 * CHUNK + 17  # several chunks and a partial one
    x, u = _batch(S)
    weight = torch.randn(S, 12, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    grads = []
    preds = []
    for fn in (rk4_step, replay_step):
        p = RigidBodyParams(1.8, J_IRIS)  # off-diagonal inertia: every J entry is exercised
        m, J = p()
        pred = fn(x, u, m, J, 0.02)
        _loss(pred, weight).backward()
        preds.append(pred.detach())
        grads.append([q.grad.clone() for q in p.parameters()])
    torch.testing.assert_close(preds[1], preds[0], rtol=1e-12, atol=1e-12)
    for ours, ref in zip(grads[1], grads[0], strict=True):
        assert ref.abs().max() > 1e-3  # a gradient worth comparing
        torch.testing.assert_close(ours, ref, rtol=1e-10, atol=1e-12)


def test_theta_gradient_does_not_depend_on_the_thread_count() -> None:
    x, u = _batch(4 * CHUNK + 5, seed=2)
    out = []
    threads = numba.get_num_threads()
    for n in (1, threads):
        numba.set_num_threads(n)
        try:
            m = torch.tensor(1.5, dtype=torch.float64, requires_grad=True)
            J = torch.tensor(J_IRIS, dtype=torch.float64, requires_grad=True)
            (replay_step(x, u, m, J, 0.02) ** 2).sum().backward()
            assert m.grad is not None
            assert J.grad is not None
            out.append(torch.cat((m.grad.reshape(1), J.grad.reshape(-1))))
        finally:
            numba.set_num_threads(threads)
    assert torch.equal(out[0], out[1])


def test_replay_prediction_dispatches_by_dtype() -> None:
    x, u = _batch(64, seed=3)
    p64 = RigidBodyParams(1.5, J_IRIS)
    m, J = p64()
    assert supports(x, u, m, J)
    assert not supports(x.float(), u.float(), m.float(), J.float())
    assert not supports(x, u.requires_grad_(), m, J)  # a control with a gradient: torch's path
    u = u.detach()
    torch.testing.assert_close(
        replay_prediction(x, u, p64, 0.02), rk4_step(x, u, m, J, 0.02), rtol=1e-12, atol=1e-12
    )
    p32 = RigidBodyParams(1.5, J_IRIS, dtype=torch.float32)  # float32: the torch reference
    m32, J32 = p32()
    torch.testing.assert_close(
        replay_prediction(x.float(), u.float(), p32, 0.02),
        rk4_step(x.float(), u.float(), m32, J32, 0.02),
        rtol=0.0,
        atol=0.0,
    )


@pytest.mark.parametrize("S", [1, CHUNK])
def test_small_batches(S: int) -> None:
    x, u = _batch(S, seed=4)
    m = torch.tensor(1.5, dtype=torch.float64)
    J = torch.tensor(J_IRIS, dtype=torch.float64)
    torch.testing.assert_close(replay_step(x, u, m, J, 0.02), rk4_step(x, u, m, J, 0.02),
                               rtol=1e-12, atol=1e-12)  # fmt: skip
