"""The one optimisation loop of the learning packages: Adam, cosine decay, a non-finite stop.

Used by :func:`impc.imperative.trainer.train`, :func:`impc.reallog.attitude.train_supervised`
and :func:`impc.reallog.replay.train_replay`. Per iteration, in this order: zero the
gradients, evaluate the loss (any mini-batch draw happens there), stop with a one-line error
on a non-finite value, back-propagate, step Adam, step the cosine schedule, then build the
curve row (``iteration``, ``loss``, the loss's parts, the metrics read after the step) and
hand it to the caller. No gradient clipping.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import Tensor

Progress = Callable[[int, int, dict[str, float]], None]
"""Called after each iteration with (done, total, last curve row)."""

LossFn = Callable[[int], tuple[Tensor, dict[str, float]]]
"""Iteration -> (loss, its parts for the curve row)."""


def adam_cosine(
    groups: list[dict[str, Any]], iterations: int
) -> tuple[torch.optim.Adam, torch.optim.lr_scheduler.LRScheduler]:
    """Adam over parameter groups (each with its ``lr``), cosine decay to 0 over ``iterations``."""
    opt = torch.optim.Adam(groups)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, iterations, eta_min=0.0)
    return opt, sched


def _no_metrics() -> dict[str, float]:
    return {}


def _no_where() -> str:
    return ""


@dataclass(frozen=True)
class NonFinite:
    """How the loop words and raises its stop on a non-finite loss.

    The message is ``non-finite {label} {value} at {unit} {it}{where()}``.

    Attributes:
        label: what the loss is called (``loss``, ``replay loss``).
        unit: ``iteration`` or ``batch``.
        error: the exception type raised.
        catch: exceptions of the loss evaluation that count as a non-finite loss.
        where: a suffix read at the stop (e.g. where the last checkpoint is).
    """

    label: str = "loss"
    unit: str = "iteration"
    error: Callable[[str], Exception] = ValueError
    catch: tuple[type[Exception], ...] = ()
    where: Callable[[], str] = field(default=_no_where)


def optimise(
    optimizer: torch.optim.Optimizer,
    scheduler: torch.optim.lr_scheduler.LRScheduler,
    iterations: range,
    loss_fn: LossFn,
    on_row: Callable[[dict[str, float]], None],
    *,
    metrics: Callable[[], dict[str, float]] = _no_metrics,
    stop: NonFinite = NonFinite(),
) -> None:
    """Run ``iterations`` of the loop of the module docstring.

    Args:
        optimizer: the Adam of :func:`adam_cosine`.
        scheduler: its cosine schedule.
        iterations: the iteration indices to run (``range(start, stop)``).
        loss_fn: the loss (and its parts) of iteration ``it``.
        on_row: called after each step with the curve row.
        metrics: values read after the step, appended to the row.
        stop: the non-finite stop.

    Raises:
        stop.error: a non-finite loss (or one of ``stop.catch`` while evaluating it).
    """
    for it in iterations:
        optimizer.zero_grad()
        try:
            loss, parts = loss_fn(it)
            value = float(loss.detach())
        except stop.catch:  # e.g. a singular inertia after a divergent step
            value = math.nan
        if not math.isfinite(value):
            raise stop.error(f"non-finite {stop.label} {value} at {stop.unit} {it}{stop.where()}")
        loss.backward()  # type: ignore[no-untyped-call]
        optimizer.step()
        scheduler.step()
        on_row({"iteration": float(it + 1), "loss": value} | parts | metrics())


def fit(
    groups: list[dict[str, Any]],
    iterations: int,
    loss_fn: LossFn,
    *,
    progress: Progress | None = None,
    metrics: Callable[[], dict[str, float]] = _no_metrics,
    stop: NonFinite = NonFinite(),
) -> list[dict[str, float]]:
    """A fresh :func:`adam_cosine` over ``groups``, ``iterations`` of :func:`optimise`; the curves.

    ``progress`` is called after each iteration with (done, ``iterations``, the row).
    """
    opt, sched = adam_cosine(groups, iterations)
    curves: list[dict[str, float]] = []

    def on_row(row: dict[str, float]) -> None:
        curves.append(row)
        if progress is not None:
            progress(int(row["iteration"]), iterations, row)

    optimise(opt, sched, range(iterations), loss_fn, on_row, metrics=metrics, stop=stop)
    return curves


__all__ = ["LossFn", "NonFinite", "Progress", "adam_cosine", "fit", "optimise"]
