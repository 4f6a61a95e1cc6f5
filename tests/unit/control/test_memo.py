"""The one-entry memo returns the previous result only for equal inputs, never under autograd."""

from __future__ import annotations

import torch

from impc.control.memo import LastCall


def test_equal_inputs_reuse_the_result_and_new_values_recompute() -> None:
    calls: list[int] = []

    def inv(J: torch.Tensor) -> torch.Tensor:
        calls.append(1)
        return torch.linalg.inv(J)

    memo = LastCall(inv)
    J = torch.diag(torch.tensor([0.03, 0.03, 0.05], dtype=torch.float64)).expand(4, 3, 3)
    first = memo(J)
    again = memo(J.clone())  # another tensor, the same values
    assert again is first
    assert len(calls) == 1
    J2 = J.clone()
    J2[2, 1, 1] = 0.031
    other = memo(J2)
    assert len(calls) == 2
    assert torch.equal(other, torch.linalg.inv(J2))
    assert not torch.equal(other, first)
    assert memo(J.float()) is not first  # another dtype is another input
    assert len(calls) == 3


def test_inputs_that_need_gradients_bypass_the_memo() -> None:
    memo = LastCall(torch.linalg.inv)
    J = torch.diag(torch.tensor([0.03, 0.03, 0.05], dtype=torch.float64)).requires_grad_()
    out = memo(J)
    out.sum().backward()
    assert J.grad is not None  # a graph was recorded
    assert memo(J) is not out
    with torch.no_grad():
        cached = memo(J)
        assert memo(J) is cached
