"""Tell a log's kind from its first bytes, so a wrong ``--kind`` is a clear error.

Magic numbers: ULog ``ULog\\x01\\x12\\x35``; ROS 1 bag ``#ROSBAG V2.0``; MCAP
``\\x89MCAP0\\r\\n``; SQLite ``SQLite format 3\\0`` (rosbag2 ``.db3``). A folder with
``metadata.yaml`` is a rosbag2 bag.
"""

from __future__ import annotations

from pathlib import Path

from impc.errors import LogError
from impc.io import schema

_MAGIC: tuple[tuple[bytes, str], ...] = (
    (b"ULog\x01\x12\x35", "ulog"),
    (b"#ROSBAG V2.0", "ros1"),
    (b"\x89MCAP0\r\n", "ros2"),
    (b"SQLite format 3\x00", "ros2"),
)
_NAMES = {"ulog": "a PX4 ULog", "ros1": "a ROS 1 bag", "ros2": "a ROS 2 bag"}


def detect_kind(path: Path) -> str | None:
    """The kind (``ulog``, ``ros1``, ``ros2``) of ``path`` by content, or None if unknown.

    Args:
        path: A file or a rosbag2 folder.

    Raises:
        LogError: ``path`` does not exist.
    """
    path = Path(path)
    if path.is_dir():
        return "ros2" if (path / schema.ROSBAG2_METADATA_FILE).is_file() else None
    if not path.is_file():
        raise LogError("file not found", path)
    with path.open("rb") as fh:
        head = fh.read(16)
    for magic, kind in _MAGIC:
        if head.startswith(magic):
            return kind
    return None


def check_kind(path: Path, kind: str) -> None:
    """Raise :class:`LogError` unless ``path``'s content is of ``kind``.

    Args:
        path: The source.
        kind: The kind the caller (config or ``--kind``) claims.
    """
    found = detect_kind(path)
    if found is None:
        raise LogError(f"not {_NAMES.get(kind, kind)}: unrecognised file content", path)
    if found != kind:
        raise LogError(f"kind {kind!r} given, but the file is {_NAMES[found]} ({found})", path)


__all__ = ["check_kind", "detect_kind"]
