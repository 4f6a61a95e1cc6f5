"""Benchmark: flight-log write and read-into-polars, ours vs. rosbags AnyReader.

Run: ``python benchmarks/io_bench.py [--n 100000] [--repeat 3]``. Writes one IMU-only
flight of n messages (200 Hz) to a temporary folder, then reads it into a polars frame with
:func:`impc.io.read_topics` and with the plain ``AnyReader`` + ``deserialize()`` loop,
and prints a table (best of ``repeat`` runs) with the ratio.
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import argparse
import datetime as dt
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from rosbags.highlevel import AnyReader

from impc.io import FlightLog, ImuSeries, read_topics, write_flight
from impc.io.schema import TOPIC_IMU
from impc.io.writer import typestore


def _flight(n: int) -> FlightLog:
    rng = np.random.default_rng(0)
    imu = ImuSeries(
        t_ns=np.arange(n, dtype=np.int64) * 5_000_000,
        gyro_rad_s=rng.normal(0.0, 0.05, (n, 3)),
        accel_m_s2=rng.normal(0.0, 0.2, (n, 3)) + np.array([0.0, 0.0, 9.81]),
        gyro_cov=np.eye(3) * 3e-5,
        accel_cov=np.eye(3) * 4e-3,
    )
    return FlightLog(imu=imu, metadata={"bench": True})


def _anyreader_polars(path: Path) -> pl.DataFrame:
    cols: dict[str, list[float | int]] = {
        k: [] for k in ("t_ns", "gx", "gy", "gz", "ax", "ay", "az")
    }
    with AnyReader([path], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == TOPIC_IMU]
        for conn, _, raw in reader.messages(connections=conns):
            m: Any = reader.deserialize(raw, conn.msgtype)
            cols["t_ns"].append(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            cols["gx"].append(m.angular_velocity.x)
            cols["gy"].append(m.angular_velocity.y)
            cols["gz"].append(m.angular_velocity.z)
            cols["ax"].append(m.linear_acceleration.x)
            cols["ay"].append(m.linear_acceleration.y)
            cols["az"].append(m.linear_acceleration.z)
    return pl.DataFrame(cols)


def _best(fn: Callable[[], object], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    """Run the benchmark and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000, help="IMU messages")
    parser.add_argument("--repeat", type=int, default=3, help="runs per measurement (best)")
    args = parser.parse_args()
    n = args.n
    flight = _flight(n)
    print(f"date: {dt.datetime.now(dt.UTC).isoformat(timespec='seconds')}")
    print(f"machine: {platform.platform()} | {platform.processor() or platform.machine()}"
          f" | cpus: {os.cpu_count()} | python {platform.python_version()}")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "flight"
        t_write = _best(lambda: write_flight(out, flight), args.repeat)
        size = sum(p.stat().st_size for p in out.iterdir())
        ours = read_topics(out)[TOPIC_IMU]
        theirs = _anyreader_polars(out)
        assert np.array_equal(ours["gyro_x_rad_s"].to_numpy(), theirs["gx"].to_numpy())
        assert np.array_equal(ours["t_ns"].to_numpy(), theirs["t_ns"].to_numpy())
        t_ours = _best(lambda: read_topics(out), args.repeat)
        t_any = _best(lambda: _anyreader_polars(out), max(1, args.repeat - 1))
    rows = [
        ("write (impc write_flight)", t_write),
        ("read -> polars (impc read_topics)", t_ours),
        ("read -> polars (AnyReader + deserialize)", t_any),
    ]
    print(f"\n{n} IMU messages, flight size {size / 1e6:.2f} MB (zstd chunks)\n")
    print(f"| {'operation':<42} | {'seconds':>8} | {'msgs/s':>12} |")
    print(f"|{'-' * 44}|{'-' * 10}|{'-' * 14}|")
    for name, sec in rows:
        print(f"| {name:<42} | {sec:8.3f} | {n / sec:12,.0f} |")
    print(f"\nread speed-up, impc vs AnyReader loop: {t_any / t_ours:.1f}x")


if __name__ == "__main__":
    main()
