"""Long logs: ingest time and peak memory of a ROS 2 bag of 15, 30 and 60 min.

The bag (rosbag2, MCAP storage, written with rosbags) has ``/imu`` (sensor_msgs/Imu, 200 Hz)
and ``/odom`` (nav_msgs/Odometry, 50 Hz): 720,000 + 180,000 messages per hour. Each ingest
(``impc.stages.ingest.ingest_file``, what ``impc-pipeline ingest FILE`` calls, with the
flight written) runs in a fresh subprocess that reports its wall time and its peak resident
set (``resource.getrusage(RUSAGE_SELF).ru_maxrss``); the RSS after the imports alone is
reported too, so the growth with the log's length is visible. Growth "no faster than
linear" means time and peak-minus-baseline per hour of log do not rise with the length.

Usage: ``PYTHONPATH=$PWD python benchmarks/long_log_bench.py [--minutes 15 30 60]
[--work /tmp/impc-long]`` (bags are cached in ``--work``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
IMU_HZ, ODOM_HZ = 200, 50

_CHILD = """
import json, resource, sys, time
from pathlib import Path
from impc.stages.ingest import ingest_file
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
ingest_file(Path(sys.argv[1]), "ros2", Path(sys.argv[2]), {"/imu": "/imu", "/odom": "/estimate"})
wall = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"wall_s": wall, "base_kib": base, "peak_kib": peak}))
"""


def write_bag(path: Path, minutes: float) -> None:
    """A rosbag2 (MCAP) with /imu at 200 Hz and /odom at 50 Hz for ``minutes``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    V3, Q, H = (
        T["geometry_msgs/msg/Vector3"],
        T["geometry_msgs/msg/Quaternion"],
        T["std_msgs/msg/Header"],
    )
    Time = T["builtin_interfaces/msg/Time"]
    n = int(minutes * 60 * IMU_HZ)
    rng = np.random.default_rng(0)
    gyro = rng.normal(0, 0.1, (n, 3))
    t0 = 1_700_000_000 * 10**9
    zeros9, zeros36 = np.zeros(9), np.zeros(36)
    tmp = path.with_name(path.name + ".tmp")
    with Writer(tmp, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        ci = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
        co = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        for i in range(n):
            t = t0 + i * (10**9 // IMU_HZ)
            head = H(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="imu")
            msg = T["sensor_msgs/msg/Imu"](
                header=head,
                orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=zeros9,
                angular_velocity=V3(x=gyro[i, 0], y=gyro[i, 1], z=gyro[i, 2]),
                angular_velocity_covariance=zeros9,
                linear_acceleration=V3(x=0.0, y=0.0, z=9.81),
                linear_acceleration_covariance=zeros9,
            )
            w.write(ci, t, ts.serialize_cdr(msg, ci.msgtype))
            if i % (IMU_HZ // ODOM_HZ) == 0:
                to = t + 1000
                pose = T["geometry_msgs/msg/Pose"](
                    position=T["geometry_msgs/msg/Point"](x=i * 1e-4, y=0.0, z=1.0),
                    orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
                )
                twist = T["geometry_msgs/msg/Twist"](
                    linear=V3(x=1.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)
                )
                odom = T["nav_msgs/msg/Odometry"](
                    header=H(stamp=Time(sec=to // 10**9, nanosec=to % 10**9), frame_id="odom"),
                    child_frame_id="base",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=zeros36),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=twist, covariance=zeros36
                    ),
                )
                w.write(co, to, ts.serialize_cdr(odom, co.msgtype))
    tmp.rename(path)


def measure(bag: Path, out: Path) -> dict[str, float]:
    """Ingest ``bag`` in a fresh subprocess: wall s, baseline and peak RSS KiB."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    res = subprocess.run(
        [sys.executable, "-c", _CHILD, str(bag), str(out)],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    out_data: dict[str, float] = json.loads(res.stdout.strip().splitlines()[-1])
    return out_data


def main() -> None:
    """Write (or reuse) the bags, ingest each, print a table per hour of log."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, nargs="+", default=[15.0, 30.0, 60.0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/impc-long"))
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    print(f"machine: {os.cpu_count()} CPUs; load before: {os.getloadavg()}")
    print("| log (min) | messages | bag MB | write s | ingest s | s per hour | "
          "RSS after imports MiB | peak RSS MiB | (peak - imports) MiB per hour |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for minutes in args.minutes:
        bag = args.work / f"long_{minutes:g}min"
        t = time.perf_counter()
        if not bag.exists():
            write_bag(bag, minutes)
        write_s = time.perf_counter() - t
        mb = sum(f.stat().st_size for f in bag.iterdir()) / 1e6
        out = args.work / f"flight_{minutes:g}min"
        subprocess.run(["rm", "-rf", str(out)], check=True)
        r = measure(bag, out)
        hours = minutes / 60
        msgs = int(minutes * 60 * (IMU_HZ + ODOM_HZ))
        base, peak = r["base_kib"] / 1024, r["peak_kib"] / 1024
        print(
            f"| {minutes:g} | {msgs} | {mb:.0f} | {write_s:.0f} | {r['wall_s']:.1f} | "
            f"{r['wall_s'] / hours:.1f} | {base:.0f} | {peak:.0f} | {(peak - base) / hours:.0f} |",
            flush=True,
        )
    print(f"load after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
