"""Vectorised CDR encoding and decoding of the schema's fixed-layout messages.

Every message type of the schema (:class:`~impc.io.schema.MsgKind`) is, in ROS 2 CDR
(little-endian XCDR1, the ``00 01 00 00`` encapsulation header), a ``std_msgs/Header``
(``int32 sec``, ``uint32 nanosec``, ``string frame_id``), for ``nav_msgs/Odometry`` and
``geometry_msgs/TransformStamped`` a second string (``child_frame_id``), then a run of
float64 values aligned to 8 bytes (counted from the end of the encapsulation header). A
``tf2_msgs/TFMessage`` of one transform is that ``TransformStamped`` after a ``uint32``
sequence length (1). Once the string lengths are known the layout is fixed,
so a batch of messages is one numpy structured array: encoding fills the fields and takes
``tobytes()``, decoding is ``np.frombuffer``. Messages whose strings differ in length have
different offsets; :func:`decode` groups them by string lengths.

Tests prove the bytes equal ``rosbags`` ``Typestore.serialize_cdr`` for each type, and the
decoded values equal ``Typestore.deserialize_cdr``.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from impc.arrays import F64, I64
from impc.io.schema import FLOAT_COUNT, MsgKind

CDR_LE_HEADER = b"\x00\x01\x00\x00"
"""Encapsulation header of little-endian plain CDR (what ROS 2 writes)."""
_NS_PER_S = 1_000_000_000
_ENCAP = 4  # bytes of encapsulation header before the aligned body
_WITH_CHILD = (MsgKind.ODOMETRY, MsgKind.TF)  # layouts with a child_frame_id string


def _prefix(kind: MsgKind) -> int:
    """Body bytes before the header: TFMessage's ``uint32`` sequence length."""
    return 4 if kind is MsgKind.TF else 0


class CdrLayoutError(ValueError):
    """A message's bytes do not match the expected fixed layout (message in one line)."""


def _align(offset: int, size: int) -> int:
    return (offset + size - 1) // size * size


@functools.lru_cache(maxsize=64)
def message_dtype(kind: MsgKind, frame_len: int, child_len: int = 0) -> np.dtype[np.void]:
    """Structured dtype of one serialised message, encapsulation header included.

    Args:
        kind: Message layout.
        frame_len: Bytes of ``header.frame_id`` on the wire, terminating NUL included.
        child_len: Bytes of ``child_frame_id`` with its NUL (``ODOMETRY`` and ``TF``, else 0).

    Returns:
        A dtype with fields ``encap`` (4 u1), (``count`` for TF), ``sec``, ``nanosec``,
        ``frame_len``, ``frame``, (``child_len``, ``child`` for Odometry and TF) and
        ``floats`` (k float64); its itemsize is the message length in bytes.
    """
    p = _prefix(kind)
    names = ["encap", "sec", "nanosec", "frame_len", "frame"]
    formats: list[object] = [("u1", (4,)), "<i4", "<u4", "<u4", ("u1", (frame_len,))]
    offsets = [0, _ENCAP + p, _ENCAP + p + 4, _ENCAP + p + 8, _ENCAP + p + 12]
    if p:
        names.append("count")
        formats.append("<u4")
        offsets.append(_ENCAP)
    end = p + 12 + frame_len  # body offset after the frame_id string
    if kind in _WITH_CHILD:
        at = _align(end, 4)
        names += ["child_len", "child"]
        formats += ["<u4", ("u1", (child_len,))]
        offsets += [_ENCAP + at, _ENCAP + at + 4]
        end = at + 4 + child_len
    count = FLOAT_COUNT[kind]
    start = _align(end, 8)
    names.append("floats")
    formats.append(("<f8", (count,)))
    offsets.append(_ENCAP + start)
    return np.dtype(
        {
            "names": names,
            "formats": formats,
            "offsets": offsets,
            "itemsize": _ENCAP + start + 8 * count,
        }
    )


def encode(
    kind: MsgKind, t_ns: I64, floats: F64, frame_id: str, child_frame_id: str = ""
) -> npt.NDArray[np.void]:
    """Serialise n messages of one layout at once.

    Args:
        kind: Message layout.
        t_ns: (n,) header stamps, integer ns, 0 <= t < 2**31 s.
        floats: (n, k) the message's float64 block (k = ``FLOAT_COUNT[kind]``).
        frame_id: ``header.frame_id`` of every message.
        child_frame_id: ``child_frame_id`` (Odometry and TF only).

    Returns:
        (n,) structured array; ``out.tobytes()`` is the n messages back to back, each
        ``out.dtype.itemsize`` bytes, byte-identical to ``serialize_cdr``.
    """
    # t_ns: (n,)  floats: (n, k)
    frame = frame_id.encode() + b"\x00"
    child = child_frame_id.encode() + b"\x00"
    has_child = kind in _WITH_CHILD
    dtype = message_dtype(kind, len(frame), len(child) if has_child else 0)
    out = np.zeros(t_ns.shape[0], dtype=dtype)
    out["encap"] = np.frombuffer(CDR_LE_HEADER, np.uint8)
    if _prefix(kind):
        out["count"] = 1
    out["sec"] = t_ns // _NS_PER_S
    out["nanosec"] = t_ns % _NS_PER_S
    out["frame_len"] = len(frame)
    out["frame"] = np.frombuffer(frame, np.uint8)
    if has_child:
        out["child_len"] = len(child)
        out["child"] = np.frombuffer(child, np.uint8)
    out["floats"] = floats
    return out


def _u32_at(buf: npt.NDArray[np.uint8], at: I64) -> I64:
    """Little-endian uint32 at each byte offset ``at`` (m,) of ``buf``."""
    idx = at[:, None] + np.arange(4)
    out: I64 = buf[idx].copy().view("<u4").ravel().astype(np.int64)
    return out


def _check_group(arr: npt.NDArray[np.void], kind: MsgKind) -> None:
    if not (arr["encap"][:, :2] == (0, 1)).all():
        raise CdrLayoutError("message is not little-endian CDR")
    if not (arr["frame"][:, -1] == 0).all():
        raise CdrLayoutError("header.frame_id is not NUL-terminated")
    if kind in _WITH_CHILD and not (arr["child"][:, -1] == 0).all():
        raise CdrLayoutError("child_frame_id is not NUL-terminated")
    if _prefix(kind) and not (arr["count"] == 1).all():
        raise CdrLayoutError("TFMessage does not hold exactly one transform")


def decode(kind: MsgKind, data: bytes, lengths: I64) -> tuple[I64, F64]:
    """Decode m serialised messages stored back to back.

    Args:
        kind: Expected message layout.
        data: The m messages concatenated.
        lengths: (m,) byte length of each message; sums to ``len(data)``.

    Returns:
        ``(t_ns, floats)``: (m,) header stamps in ns and the (m, k) float64 blocks.

    Raises:
        CdrLayoutError: A message is too short, not little-endian CDR, or its length does
            not match the layout its strings imply.
    """
    # lengths: (m,) -> t_ns: (m,), floats: (m, k)
    m = int(lengths.shape[0])
    count = FLOAT_COUNT[kind]
    if m == 0:
        return np.zeros(0, np.int64), np.zeros((0, count))
    if int(lengths.sum()) != len(data):
        raise CdrLayoutError("message lengths do not add up to the data")
    starts = np.cumsum(lengths) - lengths
    minimum = message_dtype(kind, 1, 1).itemsize
    if int(lengths.min()) < minimum:
        raise CdrLayoutError(f"message of {int(lengths.min())} bytes, shorter than {minimum}")
    buf = np.frombuffer(data, np.uint8)
    p = _prefix(kind)
    frame_len = _u32_at(buf, starts + _ENCAP + p + 8)
    child_len = np.zeros(m, np.int64)
    if kind in _WITH_CHILD:
        at = _ENCAP + (p + 12 + frame_len + 3) // 4 * 4
        if (at + 4 > lengths).any():
            raise CdrLayoutError("header.frame_id runs past the end of the message")
        child_len = _u32_at(buf, starts + at)
    keys = np.stack([frame_len, child_len], axis=1)  # (m, 2)
    if (keys == keys[0]).all():  # the usual case: one layout
        groups, inverse = keys[:1], np.zeros(m, np.int64)
    else:
        groups, inverse = np.unique(keys, axis=0, return_inverse=True)
    t_ns = np.empty(m, np.int64)
    floats = np.empty((m, count))
    for g, (flen, clen) in enumerate(groups.tolist()):
        dtype = message_dtype(kind, int(flen), int(clen))
        members = np.flatnonzero(inverse.ravel() == g)
        bad = lengths[members] != dtype.itemsize
        if bad.any():
            got = int(lengths[members][bad][0])
            raise CdrLayoutError(f"message of {got} bytes, layout needs {dtype.itemsize}")
        if groups.shape[0] == 1:
            arr = np.frombuffer(data, dtype)
        else:
            view = memoryview(data)
            s = dtype.itemsize
            chunk = b"".join(view[i : i + s] for i in starts[members].tolist())
            arr = np.frombuffer(chunk, dtype)
        _check_group(arr, kind)
        t_ns[members] = arr["sec"].astype(np.int64) * _NS_PER_S + arr["nanosec"]
        floats[members] = arr["floats"]
    return t_ns, floats


__all__ = ["CDR_LE_HEADER", "CdrLayoutError", "decode", "encode", "message_dtype"]
