"""A damaged bag's kept part as a repaired bag in a temporary folder (see
:mod:`impc.ingest.bag_salvage`), for the normal reading path to read."""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from impc.errors import LogError
from impc.ingest.bag_salvage import Salvage
from impc.ingest.bag_salvage_mcap import salvage_mcap, write_mcap
from impc.ingest.bag_salvage_ros1 import salvage_ros1, write_ros1


def _salvage_file(src: Path, dst: Path) -> tuple[Salvage, bool]:
    """Walk ``src`` (ROS 1 bag or MCAP file), write the kept part to ``dst``."""
    with src.open("rb") as fh:
        head = fh.read(8)
    if head.startswith(b"#ROSBAG "):
        s = salvage_ros1(src)
        write_ros1(s, dst)
        return s, True
    if head.startswith(b"\x89MCAP0\r\n"):
        ms = salvage_mcap(src)
        write_mcap(ms, dst)
        return ms.salvage, True
    shutil.copy(src, dst)
    return Salvage(), False


def can_salvage(path: Path) -> bool:
    """A ROS 1 bag or MCAP file, or a folder with one (sqlite3 bags are not salvaged)."""
    path = Path(path)
    if path.is_dir():
        return any(path.glob("*.mcap"))
    return path.suffix in (".bag", ".mcap")


@contextmanager
def salvaged(path: Path) -> Iterator[tuple[Path, Salvage]]:
    """The kept part of a damaged bag, as a repaired bag in a temporary folder.

    Args:
        path: A ROS 1 ``.bag``, an ``.mcap`` file or a rosbag2 folder (its ``.mcap`` files
            are salvaged, other files copied).

    Yields:
        The repaired bag (same name, in a temporary folder removed on exit) and what the walk
        kept and dropped (for a folder: over its ``.mcap`` files, in name order).

    Raises:
        LogError: Nothing salvageable (no file of a bag format in ``path``).
    """
    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="impc-salvage-") as tmp:
        out = Path(tmp) / path.name
        total, any_bag = Salvage(), False
        files = sorted(p for p in path.iterdir() if p.is_file()) if path.is_dir() else [path]
        if path.is_dir():
            out.mkdir()
        for f in files:
            dst = out / f.name if path.is_dir() else out
            if f.suffix != ".mcap" and path.is_dir():
                shutil.copy(f, dst)
                continue
            s, is_bag = _salvage_file(f, dst)
            any_bag |= is_bag
            base = len(total.messages)
            for r in s.regions:
                r.kept_before += base
            total.regions += s.regions
            total.messages += s.messages
            total.topics.update(s.topics)
        if not any_bag:
            raise LogError("not a readable bag (no ROS 1 or MCAP file to salvage)", path)
        yield out, total


__all__ = ["can_salvage", "salvaged"]
