"""Timestamp checks and segment runs on hand-made time lines."""

from __future__ import annotations

import numpy as np

from impc.ingest.quality import assess, longest_run, repair_order, true_runs
from impc.ingest.sources import QualityConfig

MS = 1_000_000


def test_clean_200_hz() -> None:
    t = np.arange(1000, dtype=np.int64) * 5 * MS
    rep = assess(t, 0, QualityConfig())
    assert rep["count"] == 1000
    assert rep["rate_hz"] == 200.0
    assert rep["duration_s"] == 4.995
    assert rep["gaps"]["count"] == 0
    assert rep["duplicates"] == 0
    assert rep["non_monotonic"] == 0
    assert rep["rate_changes"]["count"] == 0


def test_gap_duplicates_disorder_rate_change() -> None:
    t = list(np.arange(400) * 5 * MS)  # 2 s at 200 Hz
    t += list(2_000 * MS + np.arange(1, 101) * 5 * MS + 100 * MS)  # a 110 ms gap, then 0.5 s
    t += list(t[-1] + np.arange(1, 201) * 10 * MS)  # 2 s at 100 Hz: a rate change
    t = np.asarray(t, dtype=np.int64)
    t = np.insert(t, 10, t[10])  # one duplicate
    t[[20, 21]] = t[[21, 20]]  # one swap: one step backwards
    rep = assess(t, 0, QualityConfig())
    assert rep["duplicates"] == 1
    assert rep["non_monotonic"] == 1
    big = [g for g in rep["gaps"]["longest"] if g["duration_s"] > 0.05]
    assert big == [{"at_s": 1.995, "duration_s": 0.11}]
    # 110 ms / 5 ms - 1 = 21 for the gap; each 10 ms step (2 x period) is not a gap.
    assert rep["gaps"]["count"] == 1
    assert rep["dropped_samples_est"] == 21
    # 1 s windows from the first sample: [0, 2) at 200 Hz; [2, 3) holds the gap and the
    # switch, [3, 4) is at 100 Hz: 239 samples in 2 s; the partial last window is skipped.
    assert rep["rate_changes"] == {
        "count": 1,
        "runs": [{"from_s": 2.0, "to_s": 4.0, "rate_hz": 119.5}],
    }
    idx = repair_order(t)
    assert len(idx) == len(t) - 1
    assert (np.diff(t[idx]) > 0).all()


def test_runs() -> None:
    m = np.array([0, 1, 1, 0, 1, 1, 1, 0, 1], dtype=bool)
    assert true_runs(m) == [(1, 3), (4, 7), (8, 9)]
    assert longest_run(m) == (4, 7)
    assert longest_run(np.zeros(3, dtype=bool)) is None
