"""The deterministic cut of a stage's flight list into shards.

A shard is a tuple of flight indices into the stage's plan. The cut depends only on the
plan (each flight's duration, in plan order) and the shard size: flights of one duration
are consecutive runs of at most ``size`` indices, in plan order, durations in order of
first appearance. It never depends on the executor or the number of workers, and a flight's
seed comes from its index (DESIGN §2), so a shard's seeds are fixed before any worker
exists.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence


def shard_indices(keys: Sequence[Hashable], size: int | None = None) -> list[tuple[int, ...]]:
    """Indices of ``keys`` grouped by equal key (first-appearance order), cut every ``size``.

    Args:
        keys: one key per flight, in plan order (the flight duration, s: a batch shares one).
        size: most flights per shard; None: one shard per key.

    Returns:
        The shards; their concatenation is a permutation of ``range(len(keys))``.
    """
    if size is not None and size < 1:
        raise ValueError(f"size: need at least one flight per shard, got {size}")
    groups: dict[Hashable, list[int]] = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    out: list[tuple[int, ...]] = []
    for idx in groups.values():
        step = size or len(idx)
        out += [tuple(idx[i : i + step]) for i in range(0, len(idx), step)]
    return out


__all__ = ["shard_indices"]
