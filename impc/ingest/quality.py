"""Timestamp quality (gaps, dropouts, duplicates, disorder, rate changes) and segment choice.

Definitions, for one topic's sample times ``t`` in source order, ``dt = diff(t)`` and the
nominal period ``T = median(dt > 0)``:

- *non-monotonic*: samples with ``t[i] < t[i-1]``; *duplicates*: samples whose time equals
  an earlier one (after sorting). The stage repairs both (stable sort, keep the first).
- *gap*: a step ``dt > gap_factor · T`` in the sorted times; its *dropped samples* estimate
  is ``round(dt / T) − 1``.
- *rate change*: a run of whole windows of ``rate_window_s`` whose sample rate differs from
  ``1 / T`` by more than ``rate_tolerance`` (relative); gaps show up here too.

All reported times are seconds relative to ``t0_ns`` (the flight's first IMU sample), so the
report is independent of the source clock.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from impc.arrays import I64, Mask
from impc.ingest.sources import QualityConfig

_MAX_LISTED = 20  # longest gaps / rate-change runs written out in full


def _s(ns: int | np.integer[Any], t0_ns: int) -> float:
    return round((int(ns) - t0_ns) * 1e-9, 6)


def repair_order(t_ns: I64) -> I64:
    """Indices that sort ``t_ns`` (n,) stably and drop repeated times (keep the first): (m,)."""
    order = np.argsort(t_ns, kind="stable")
    st = t_ns[order]
    keep = np.ones(len(st), dtype=bool)
    keep[1:] = st[1:] != st[:-1]
    out: I64 = order[keep].astype(np.int64)
    return out


def assess(t_ns: I64, t0_ns: int, cfg: QualityConfig) -> dict[str, Any]:
    """Quality report of one topic's sample times, YAML-able and deterministic.

    Args:
        t_ns: Sample times (n,) in source order, ns.
        t0_ns: Reference time (ns) for the reported instants.
        cfg: Thresholds.

    Returns:
        ``count``, ``duration_s``, ``rate_hz`` (1/T), ``non_monotonic``, ``duplicates``,
        ``gaps`` (count, total_s, max_s, longest list), ``dropped_samples_est``,
        ``rate_changes`` (count and longest runs).
    """
    n = len(t_ns)
    report: dict[str, Any] = {"count": n}
    if n < 2:
        return report | {"duration_s": 0.0, "rate_hz": 0.0}
    report["non_monotonic"] = int((np.diff(t_ns) < 0).sum())
    st = np.sort(t_ns, kind="stable")
    d = np.diff(st)
    report["duplicates"] = int((d == 0).sum())
    pos = d[d > 0]
    period = float(np.median(pos)) if len(pos) else 0.0
    report["duration_s"] = round(float(st[-1] - st[0]) * 1e-9, 6)
    report["rate_hz"] = round(1e9 / period, 3) if period else 0.0
    if not period:
        return report
    big = np.flatnonzero(d > cfg.gap_factor * period)
    dropped = np.rint(d[big] / period).astype(np.int64) - 1
    longest = big[np.argsort(-d[big], kind="stable")][:_MAX_LISTED]
    report["gaps"] = {
        "count": len(big),
        "total_s": round(float(d[big].sum()) * 1e-9, 6),
        "max_s": round(float(d[big].max()) * 1e-9, 6) if len(big) else 0.0,
        "longest": [
            {"at_s": _s(st[i], t0_ns), "duration_s": round(float(d[i]) * 1e-9, 6)}
            for i in sorted(longest.tolist())
        ],
    }
    report["dropped_samples_est"] = int(dropped.sum())
    report["rate_changes"] = _rate_changes(st, period, t0_ns, cfg)
    return report


def _rate_changes(st: I64, period: float, t0_ns: int, cfg: QualityConfig) -> dict[str, Any]:
    """Runs of whole windows whose rate is off nominal; ``st`` (n,) sorted times, ns.

    Only occupied windows are materialised (at most n): a corrupted time far from the rest
    makes a span of billions of windows, so the empty ones are handled as intervals.
    """
    w_ns = int(cfg.rate_window_s * 1e9)
    nwin = int((st[-1] - st[0]) // w_ns)
    if nwin < 1:
        return {"count": 0, "runs": []}
    idx = (st - st[0]) // w_ns
    win, counts = np.unique(idx[idx < nwin], return_counts=True)
    nominal = 1e9 / period
    off = np.abs(counts / cfg.rate_window_s - nominal) > cfg.rate_tolerance * nominal
    empty_off = nominal > cfg.rate_tolerance * nominal  # an empty window has rate 0
    # Intervals [a, b) of windows with one state: each occupied window, then the empty gap.
    pieces: list[tuple[int, int, bool]] = []
    for k, (w, o) in enumerate(zip(win.tolist(), off.tolist(), strict=True)):
        pieces.append((w, w + 1, o))
        nxt = int(win[k + 1]) if k + 1 < len(win) else nwin
        if nxt > w + 1:
            pieces.append((w + 1, nxt, empty_off))
    runs: list[tuple[int, int]] = []
    for a, b, o in pieces:
        if not o:
            continue
        if runs and runs[-1][1] == a:
            runs[-1] = (runs[-1][0], b)
        else:
            runs.append((a, b))
    runs.sort(key=lambda r: (-(r[1] - r[0]), r[0]))
    listed = sorted(runs[:_MAX_LISTED])
    csum = np.concatenate(([0], np.cumsum(counts)))

    def mean_rate(a: int, b: int) -> float:
        lo, hi = np.searchsorted(win, [a, b])
        if b - a <= 1 << 20:  # as the dense mean over windows, to the last bit
            dense = np.zeros(b - a)
            dense[win[lo:hi] - a] = counts[lo:hi]
            return float((dense / cfg.rate_window_s).mean())
        return float(csum[hi] - csum[lo]) / cfg.rate_window_s / (b - a)

    return {
        "count": len(runs),
        "runs": [
            {
                "from_s": _s(st[0] + a * w_ns, t0_ns),
                "to_s": _s(st[0] + b * w_ns, t0_ns),
                "rate_hz": round(mean_rate(a, b), 3),
            }
            for a, b in listed
        ],
    }


def true_runs(mask: Mask) -> list[tuple[int, int]]:
    """Half-open index runs ``[a, b)`` where ``mask`` (n,) is True, in order."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def longest_run(mask: Mask) -> tuple[int, int] | None:
    """The longest True run ``[a, b)`` of ``mask`` (n,) (the earliest on ties), or None."""
    runs = true_runs(mask)
    if not runs:
        return None
    return max(runs, key=lambda r: (r[1] - r[0], -r[0]))


__all__ = ["assess", "longest_run", "repair_order", "true_runs"]
