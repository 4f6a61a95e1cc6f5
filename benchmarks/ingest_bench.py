"""Ingest of a real PX4 ULog end to end vs pyulog's own parse of the same file (the floor).

Run: ``python benchmarks/ingest_bench.py [FILE]``. Prints machine, date, both times (best
of ``REPEATS``) and the ratio. Goal: ingest <= 2 s and <= 5x the pyulog parse.
"""

from __future__ import annotations

import datetime
import platform
import sys
import tempfile
import time
from pathlib import Path

from pyulog import ULog

from impc.stages.ingest import ingest_file

REPO = Path(__file__).resolve().parents[1]
DEFAULT = REPO / "datasets" / "samples" / "px4_real_flight_stabilized.ulg"
REPEATS = 5


def _best(fn: object) -> float:
    assert callable(fn)
    times = []
    for _ in range(REPEATS):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    """Time both and print the comparison."""
    src = Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "flight"
        floor = _best(lambda: ULog(str(src)))
        ours = _best(lambda: ingest_file(src, "ulog", out, select="in_air"))
    print(f"machine : {platform.node()} {platform.machine()} {platform.processor() or ''}")
    print(f"python  : {platform.python_version()}  date: {datetime.date.today().isoformat()}")
    print(f"file    : {src.name} ({src.stat().st_size / 1e6:.1f} MB)")
    print(f"pyulog parse (floor)   : {floor:.3f} s")
    print(f"impc ingest end to end : {ours:.3f} s")
    print(f"ratio                  : {ours / floor:.1f}x  (goal <= 5x, <= 2 s)")


if __name__ == "__main__":
    main()
