"""A one-entry memo for pure tensor functions the closed loop calls with the same inputs.

In a closed-loop flight the MPC is rebuilt every 20 ms from the same believed mass and
inertia and the same hover reference, so it inverts the same 3 × 3 inertias and solves the
same mixer system at every call (~0.1 ms each at B = 4). :class:`LastCall` returns the
previous result when every input equals the previous one (``torch.equal``: same shape,
dtype and values), the same bytes the function would compute again. It is bypassed while
autograd records, so gradients never see a cached tensor.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

import torch
from torch import Tensor

R = TypeVar("R")


class LastCall(Generic[R]):
    """``fn(*inputs)``, returned from the last call when the inputs are equal to its inputs.

    Args:
        fn: a pure function of tensors (its result depends on their values only); the result
            is shared between calls, so callers must not modify it in place.
    """

    def __init__(self, fn: Callable[..., R]):
        self._fn = fn
        # inputs and result in one tuple, replaced in one assignment (safe across threads)
        self._last: tuple[tuple[Tensor, ...], R] | None = None

    def __call__(self, *inputs: Tensor) -> R:
        """The value of ``fn(*inputs)``."""
        if torch.is_grad_enabled() and any(t.requires_grad for t in inputs):
            return self._fn(*inputs)
        last = self._last
        if (
            last is not None
            and len(inputs) == len(last[0])
            and all(
                a.dtype == b.dtype and a.device == b.device and torch.equal(a, b)
                for a, b in zip(inputs, last[0], strict=True)
            )
        ):
            return last[1]
        with torch.no_grad():
            result = self._fn(*inputs)
        self._last = (tuple(t.detach().clone() for t in inputs), result)
        return result


__all__ = ["LastCall"]
