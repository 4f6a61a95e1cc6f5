"""Inputs of the corruption harness: sound bases for every reader, and how to damage them.

Bases: the sample ULogs cropped to their definitions plus :data:`ULOG_CROP_BYTES` of data,
small ROS 1 / rosbag2 sqlite3 / rosbag2 MCAP bags written with rosbags, one of our flights,
``params.yaml`` and ``sources.yaml``. Damage: :func:`corrupt` (kinds listed in
:mod:`harness`).
"""

from __future__ import annotations

import random
import shutil
import struct
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "datasets" / "samples"
ULOG_CROP_BYTES = 60_000  # of the data section, after the definitions


# --- base inputs -------------------------------------------------------------------------


def _crop_ulog(raw: bytes, data_bytes: int) -> bytes:
    """The header, definitions and the first ``data_bytes`` of the data section (whole msgs)."""
    pos, first_a = 16, None
    while pos + 3 <= len(raw):
        size, typ = struct.unpack_from("<HB", raw, pos)
        if typ == ord("A") and first_a is None:
            first_a = pos
        if first_a is not None and pos - first_a > data_bytes:
            break
        pos += 3 + size
    return raw[:pos]


def _write_bags(root: Path) -> dict[str, Path]:
    """Small IMU (200 Hz, 1 s) + odometry (50 Hz) bags: ROS 1, rosbag2 sqlite3 and MCAP."""
    import numpy as np
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    out = {}
    for name in ("ros1", "ros2_db3", "ros2_mcap"):
        ros1 = name == "ros1"
        ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        T = ts.types
        path = root / ("base.bag" if ros1 else name)
        writer: Any
        if ros1:
            writer, ser = Writer1(path), ts.serialize_ros1
        else:
            plugin = StoragePlugin.MCAP if name == "ros2_mcap" else StoragePlugin.SQLITE3
            writer, ser = Writer2(path, version=8, storage_plugin=plugin), ts.serialize_cdr
        H = T["std_msgs/msg/Header"]
        V3, Q = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Quaternion"]

        def head(t: int, frame: str, i: int, H: Any = H, T: Any = T, ros1: bool = ros1) -> Any:
            stamp = T["builtin_interfaces/msg/Time"](sec=t // 10**9, nanosec=t % 10**9)
            return H(stamp=stamp, frame_id=frame, **({"seq": i} if ros1 else {}))

        with writer:
            ci = writer.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
            co = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
            t0 = 1_700_000_000 * 10**9
            for i in range(200):
                t = t0 + i * 5_000_000
                imu = T["sensor_msgs/msg/Imu"](
                    header=head(t, "imu", i),
                    orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=np.zeros(9),
                    angular_velocity=V3(x=0.01 * i, y=0.0, z=0.1),
                    angular_velocity_covariance=np.zeros(9),
                    linear_acceleration=V3(x=0.0, y=0.0, z=9.81),
                    linear_acceleration_covariance=np.zeros(9),
                )
                writer.write(ci, t, ser(imu, ci.msgtype))
                if i % 4 == 0:
                    pose = T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](x=0.01 * i, y=0.0, z=1.0),
                        orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
                    )
                    twist = T["geometry_msgs/msg/Twist"](
                        linear=V3(x=1.0, y=0.0, z=0.0), angular=V3(x=0.0, y=0.0, z=0.0)
                    )
                    odom = T["nav_msgs/msg/Odometry"](
                        header=head(t + 1000, "odom", i),
                        child_frame_id="base",
                        pose=T["geometry_msgs/msg/PoseWithCovariance"](
                            pose=pose, covariance=np.zeros(36)
                        ),
                        twist=T["geometry_msgs/msg/TwistWithCovariance"](
                            twist=twist, covariance=np.zeros(36)
                        ),
                    )
                    writer.write(co, t + 1000, ser(odom, co.msgtype))
        out[name] = path
    return out


def build_bases(root: Path) -> list[tuple[str, str, Path]]:
    """Sound inputs for every reader: ``(reader, name, path)``; folders for rosbag2 / flights."""
    from impc.stages.ingest import ingest_file

    bases: list[tuple[str, str, Path]] = []
    for f in sorted(SAMPLES.glob("*.ulg")):
        p = root / f"{f.stem}.crop.ulg"
        p.write_bytes(_crop_ulog(f.read_bytes(), ULOG_CROP_BYTES))
        bases.append(("ulog", p.name, p))
    bags = _write_bags(root)
    bases += [(name, path.name, path) for name, path in bags.items()]
    flight = ingest_file(bases[0][2], "ulog", root / "flight")
    bases.append(("flight", "flight(px4 crop)", flight))
    for name in ("params.yaml", "sources.yaml"):
        p = root / name
        shutil.copy(REPO / "pipeline" / name, p)
        bases.append((name.split(".")[0], name, p))
    return bases


# --- corruption ---------------------------------------------------------------------------


def _length_fields(reader: str, raw: bytes, rng: random.Random) -> list[tuple[int, str]]:
    """Offsets and struct formats of the format's length fields in ``raw``."""
    out: list[tuple[int, str]] = []
    if reader == "ulog":
        pos = 16
        while pos + 3 <= len(raw):
            out.append((pos, "<H"))
            pos += 3 + struct.unpack_from("<H", raw, pos)[0]
    elif raw.startswith(b"\x89MCAP0\r\n"):
        pos = 8
        while pos + 9 <= len(raw) - 8:
            out.append((pos + 1, "<Q"))
            pos += 9 + struct.unpack_from("<Q", raw, pos + 1)[0]
    elif raw.startswith(b"#ROSBAG V2.0\n"):
        pos = 13
        while pos + 4 <= len(raw):
            hlen = struct.unpack_from("<I", raw, pos)[0]
            if pos + 8 + hlen > len(raw):
                break
            dlen = struct.unpack_from("<I", raw, pos + 4 + hlen)[0]
            out += [(pos, "<I"), (pos + 4 + hlen, "<I")]
            pos += 8 + hlen + dlen
    return out or [(rng.randrange(max(1, len(raw) - 8)), "<I")]  # sqlite, YAML: any word


def corrupt(reader: str, raw: bytes, kind: str, rng: random.Random) -> bytes:
    """A damaged copy of ``raw`` (the bytes of one file of a ``reader`` input)."""
    n = len(raw)
    if n == 0:
        return b"\x00"
    at = rng.randrange(n)
    size = min(n - at, rng.randint(1, 4096))
    if kind == "truncate":
        return raw[: rng.randrange(n)]
    if kind == "flip":
        out = bytearray(raw)
        for _ in range(rng.randint(1, 8)):
            out[rng.randrange(n)] = rng.randrange(256)
        return bytes(out)
    if kind == "zero":
        return raw[:at] + bytes(size) + raw[at + size :]
    if kind == "duplicate":
        return raw[: at + size] + raw[at : at + size] + raw[at + size :]
    if kind == "delete":
        return raw[:at] + raw[at + size :]
    if kind == "hostile":
        return _hostile(raw, rng)
    fields = _length_fields(reader, raw, rng)
    off, fmt = fields[rng.randrange(len(fields))]
    width = struct.calcsize(fmt)
    if off + width > n:
        return raw
    top = (1 << (8 * width)) - 1
    old = struct.unpack_from(fmt, raw, off)[0]
    value = rng.choice([0, top, top // 2, rng.randrange(top), max(0, old + rng.randint(-9, 9))])
    out = bytearray(raw)
    struct.pack_into(fmt, out, off, value)
    return bytes(out)


def _hostile(raw: bytes, rng: random.Random) -> bytes:
    choice = rng.randrange(4)
    if choice == 0:  # billion laughs
        lines = ['a0: &a0 ["x", "x", "x", "x", "x", "x", "x", "x", "x", "x"]']
        lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
        return ("\n".join(lines) + "\ningest: *a8\nsources: *a8\n").encode()
    if choice == 1:  # deep nesting
        depth = rng.choice([500, 5_000, 50_000])
        return b"ingest: " + b"[" * depth + b"]" * depth + b"\n"
    if choice == 2:  # a big but flat file
        return raw + b"\n# " + b"x" * rng.choice([10**5, 10**7]) + b"\n"
    return raw.replace(b": ", b": !!python/object/apply:os.system ['true'] ", 1)
