"""Flight logs: the schema (defined once), the rosbag2/MCAP writer and the polars reader.

``write_flight`` stores a :class:`FlightLog` as a rosbag2 folder with one zstd-chunked MCAP
file; ``read_flight`` / ``read_topics`` / ``read_flights`` read it back (exactly). Topic
names, message types and column names live in :mod:`impc.io.schema`.
"""

from impc.io.flight import FlightLog, ImuSeries, PoseSeries, StateSeries, WrenchSeries
from impc.io.reader import (
    FlightData,
    FlightMetadata,
    find_flights,
    read_flight,
    read_flight_data,
    read_flights,
    read_metadata,
    read_topics,
)
from impc.io.schema import SCHEMA_VERSION
from impc.io.writer import write_flight

__all__ = [
    "SCHEMA_VERSION",
    "FlightData",
    "FlightLog",
    "FlightMetadata",
    "ImuSeries",
    "PoseSeries",
    "StateSeries",
    "WrenchSeries",
    "find_flights",
    "read_flight",
    "read_flight_data",
    "read_flights",
    "read_metadata",
    "read_topics",
    "write_flight",
]
