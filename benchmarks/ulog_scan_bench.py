"""Cost of the ULog pre-scan (:mod:`impc.ingest.ulog_scan`) next to pyulog's own parse.

For each sample ULog: pyulog alone (``ULog(BytesIO(raw), wanted)``, what ingest ran before
the pre-scan) and the pre-scan (``scan_ulog``) plus the same parse, best of ``--repeat``
runs of process time. Usage: ``PYTHONPATH=$PWD python benchmarks/ulog_scan_bench.py``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import time
from pathlib import Path

from pyulog import ULog

from impc.ingest.ulog import DEFAULT_ULOG_MAP
from impc.ingest.ulog_scan import scan_ulog

SAMPLES = Path(__file__).resolve().parents[1] / "datasets" / "samples"
WANTED = [  # what read_ulog asks pyulog for with the default map
    *DEFAULT_ULOG_MAP, "vehicle_angular_velocity", "vehicle_local_position",
    "vehicle_angular_velocity_groundtruth", "vehicle_local_position_groundtruth",
    "vehicle_torque_setpoint", "vehicle_status", "vehicle_land_detected", "actuator_motors",
    "battery_status",
]  # fmt: skip


def _best(fn: object, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.process_time()
        fn()  # type: ignore[operator]
        best = min(best, time.process_time() - t)
    return best


def main() -> None:
    """Print one table row per sample log."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    print(f"load before: {os.getloadavg()}")
    print("| log | MB | pyulog s | pre-scan s | pre-scan + pyulog s | overhead |")
    print("|---|---|---|---|---|---|")
    for f in sorted(SAMPLES.glob("*.ulg")):
        raw = f.read_bytes()

        def parse(raw: bytes = raw) -> None:
            with contextlib.redirect_stdout(io.StringIO()):
                ULog(io.BytesIO(raw), WANTED)

        def scan_and_parse(raw: bytes = raw) -> None:
            parse(scan_ulog(raw).clean(raw))

        p = _best(parse, args.repeat)
        s = _best(lambda raw=raw: scan_ulog(raw), args.repeat)
        both = _best(scan_and_parse, args.repeat)
        print(f"| {f.name} | {len(raw) / 1e6:.2f} | {p:.3f} | {s:.3f} | {both:.3f} | "
              f"{100 * (both - p) / p:+.0f} % |")  # fmt: skip
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
