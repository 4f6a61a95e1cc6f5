"""The one optimisation loop: the same ops in the same order as the loop written out by hand."""

from __future__ import annotations

import math

import pytest
import torch
from torch import Tensor, nn

from impc.errors import ImpcError
from impc.imperative.optim import NonFinite, adam_cosine, fit, optimise


def _model() -> tuple[nn.Sequential, nn.Linear, nn.Linear]:
    """A small network (seeded init), its first layer and its head."""
    torch.manual_seed(3)
    first, head = nn.Linear(4, 8), nn.Linear(8, 1)
    return nn.Sequential(first, nn.Tanh(), head).double(), first, head


def _data() -> tuple[Tensor, Tensor]:
    g = torch.Generator().manual_seed(5)
    return torch.randn(32, 4, generator=g, dtype=torch.float64), torch.randn(
        32, 1, generator=g, dtype=torch.float64
    )


def test_fit_is_the_hand_written_loop_bit_for_bit() -> None:
    x, y = _data()
    iterations = 7

    ref, ref_first, ref_head = _model()
    opt = torch.optim.Adam([{"params": list(ref_first.parameters()), "lr": 0.01},
                            {"params": list(ref_head.parameters()), "lr": 0.003}])  # fmt: skip
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, iterations, eta_min=0.0)
    gen = torch.Generator().manual_seed(1)
    want: list[dict[str, float]] = []
    for it in range(iterations):
        opt.zero_grad()
        idx = torch.randperm(32, generator=gen)[:10]
        loss = (ref(x[idx]) - y[idx]).pow(2).mean()
        value = float(loss.detach())
        loss.backward()
        opt.step()
        sched.step()
        want.append({"iteration": float(it + 1), "loss": value, "w": float(ref_head.bias)})

    got_model, got_first, got_head = _model()
    gen2 = torch.Generator().manual_seed(1)

    def loss_fn(it: int) -> tuple[Tensor, dict[str, float]]:
        idx = torch.randperm(32, generator=gen2)[:10]
        return (got_model(x[idx]) - y[idx]).pow(2).mean(), {}

    seen: list[tuple[int, int]] = []
    groups = [{"params": list(got_first.parameters()), "lr": 0.01},
              {"params": list(got_head.parameters()), "lr": 0.003}]  # fmt: skip
    got = fit(groups, iterations, loss_fn, progress=lambda d, t, _: seen.append((d, t)),
              metrics=lambda: {"w": float(got_head.bias)})  # fmt: skip
    assert got == want
    assert seen == [(i + 1, iterations) for i in range(iterations)]
    for a, b in zip(ref.parameters(), got_model.parameters(), strict=True):
        assert torch.equal(a, b)


def test_row_keys_in_order_loss_parts_then_metrics() -> None:
    p = nn.Parameter(torch.ones(2, dtype=torch.float64))
    rows: list[dict[str, float]] = []
    opt, sched = adam_cosine([{"params": [p], "lr": 0.1}], 2)
    optimise(opt, sched, range(2), lambda it: ((p * p).sum(), {"part": 1.0}), rows.append,
             metrics=lambda: {"after": 2.0})  # fmt: skip
    assert [list(r) for r in rows] == [["iteration", "loss", "part", "after"]] * 2


@pytest.mark.parametrize(
    ("stop", "error", "message"),
    [
        (NonFinite("replay loss"), ValueError, "non-finite replay loss nan at iteration 1"),
        (NonFinite("loss", "batch", ImpcError, (), lambda: "; kept"), ImpcError,
         "non-finite loss nan at batch 1; kept"),
    ],
)  # fmt: skip
def test_non_finite_stops_with_one_line(stop: NonFinite, error: type, message: str) -> None:
    p = nn.Parameter(torch.ones(1, dtype=torch.float64))
    opt, sched = adam_cosine([{"params": [p], "lr": 0.1}], 3)
    rows: list[dict[str, float]] = []

    def loss_fn(it: int) -> tuple[Tensor, dict[str, float]]:
        return (p * (math.nan if it == 1 else 1.0)).sum(), {}

    with pytest.raises(error) as exc:
        optimise(opt, sched, range(3), loss_fn, rows.append, stop=stop)
    assert str(exc.value) == message
    assert len(rows) == 1


def test_caught_evaluation_error_counts_as_non_finite() -> None:
    p = nn.Parameter(torch.ones(1, dtype=torch.float64))
    opt, sched = adam_cosine([{"params": [p], "lr": 0.1}], 1)

    def loss_fn(it: int) -> tuple[Tensor, dict[str, float]]:
        raise RuntimeError("singular")

    with pytest.raises(ImpcError, match="non-finite loss nan at batch 0"):
        optimise(opt, sched, range(1), loss_fn, lambda r: None,
                 stop=NonFinite("loss", "batch", ImpcError, (RuntimeError,)))  # fmt: skip
    with pytest.raises(RuntimeError, match="singular"):
        optimise(opt, sched, range(1), loss_fn, lambda r: None)
