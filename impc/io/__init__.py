"""Flight logs: the schema (defined once), the rosbag2/MCAP writer and the polars reader.

``write_flight`` stores a :class:`FlightLog` as a rosbag2 folder with one zstd-chunked MCAP
file; ``read_flight`` / ``read_topics`` / ``read_flights`` read it back (exactly). Topic
names, message types and column names live in :mod:`impc.io.schema`.
"""

from __future__ import annotations

import importlib
from typing import Any

# Re-exports load on first use (PEP 562), so that ``impc.io.schema`` — which configs and the
# command line need — does not pull in polars, mcap and rosbags.
_HOME = {
    "FlightLog": "flight", "ImuSeries": "flight", "PoseSeries": "flight",
    "StateSeries": "flight", "WrenchSeries": "flight",
    "FlightData": "reader", "FlightMetadata": "reader", "find_flights": "reader",
    "read_flight": "reader", "read_flight_data": "reader", "read_flights": "reader",
    "read_metadata": "reader", "read_topics": "reader",
    "SCHEMA_VERSION": "schema", "write_flight": "writer",
}  # fmt: skip


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module 'impc.io' has no attribute {name!r}")
    return getattr(importlib.import_module(f"impc.io.{_HOME[name]}"), name)


__all__ = sorted(_HOME)  # every name resolves through __getattr__
