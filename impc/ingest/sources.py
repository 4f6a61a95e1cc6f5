"""Typed models of ``pipeline/sources.yaml``: which real logs to ingest, and how.

Example::

    sources:
      - name: px4_real_flight
        file: datasets/samples/px4_real_flight_stabilized.ulg
        kind: ulog
        segment: {select: in_air}
      - name: husky
        file: datasets/samples/ros1_husky_imu.bag
        kind: ros1
        topics: {/imu/data: /imu, /husky_velocity_controller/odom: /estimate}

``topics`` maps a source topic (for ULog: a message name such as ``sensor_combined``) to a
schema topic (:data:`impc.io.schema.TOPIC_SPECS`); omitted, a ULog uses the PX4 defaults and
a bag its only ``sensor_msgs/Imu`` topic. Unknown keys are errors.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from impc.config import StrictConfig
from impc.io import schema

Kind = Literal["ros1", "ros2", "ulog"]
Selection = Literal["all", "armed", "in_air"]


class SegmentConfig(StrictConfig):
    """Which part of the log becomes the flight."""

    select: Selection = Field(
        "all",
        description="all samples, or the longest armed / in-air (armed and not landed) run",
    )
    window_s: tuple[float, float] | None = Field(
        None, description="[start, end] in s from the first IMU sample, applied first"
    )

    @field_validator("window_s")
    @classmethod
    def _ordered(cls, v: tuple[float, float] | None) -> tuple[float, float] | None:
        if v is not None and not 0.0 <= v[0] < v[1]:
            raise ValueError("window_s must be [start, end] with 0 <= start < end")
        return v


class QualityConfig(StrictConfig):
    """Thresholds of the timestamp checks (see :mod:`impc.ingest.quality`)."""

    gap_factor: float = Field(2.5, gt=1.0, description="gap: step > gap_factor x median step")
    rate_window_s: float = Field(1.0, gt=0.0, description="window of the rate-change check, s")
    rate_tolerance: float = Field(
        0.2, gt=0.0, description="rate change: |rate - nominal| > tolerance x nominal"
    )


class SourceConfig(StrictConfig):
    """One real log."""

    name: str = Field(
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", description="output folder datasets/real/<name>"
    )
    file: Path = Field(description="log file or rosbag2 folder, relative to the repo root")
    kind: Kind = Field(description="ros1 (.bag), ros2 (.db3, .mcap, folder) or ulog (.ulg)")
    topics: dict[str, str] | None = Field(
        None, description="source topic -> schema topic; omitted: defaults for the kind"
    )
    stamp: Literal["header", "receive"] = Field(
        "header", description="bags: sample time from header.stamp or the receive time"
    )
    odom_twist_frame: Literal["child", "world"] = Field(
        "child", description="bags: frame of Odometry twist.linear (REP 105: child)"
    )
    segment: SegmentConfig = Field(default_factory=SegmentConfig)
    strict: bool = Field(
        False,
        description=(
            "refuse a damaged source with a one-line error; false: keep what validates "
            "(ULog: damaged messages and unusable non-IMU messages dropped; ROS 1 and MCAP "
            "bags: damaged records and chunks dropped, reading resumed at the next valid "
            "record; any bag: messages that do not deserialise dropped) and list what was "
            "dropped (message ids, byte offsets, time ranges, counts) under "
            "quality.source_damage in the flight metadata"
        ),
    )

    @field_validator("topics")
    @classmethod
    def _schema_topics(cls, v: dict[str, str] | None) -> dict[str, str] | None:
        if v is None:
            return v
        if bad := sorted(t for t in v.values() if t not in schema.TOPIC_SPECS):
            raise ValueError(f"unknown schema topics {bad}; known: {sorted(schema.TOPIC_SPECS)}")
        if len(set(v.values())) != len(v):
            raise ValueError("two source topics map to the same schema topic")
        return v

    @model_validator(mode="after")
    def _segment_needs_ulog(self) -> SourceConfig:
        if self.kind != "ulog" and self.segment.select != "all":
            raise ValueError(f"segment.select={self.segment.select} needs PX4 state (ulog)")
        return self

    def topic_fields(self) -> dict[str, str] | None:
        """The topic map with schema topics replaced by FlightLog field names."""
        if self.topics is None:
            return None
        return {src: schema.TOPIC_SPECS[dst].field for src, dst in self.topics.items()}


class SourcesFile(StrictConfig):
    """The whole ``sources.yaml``."""

    sources: list[SourceConfig] = Field(min_length=1)

    @field_validator("sources")
    @classmethod
    def _unique(cls, v: list[SourceConfig]) -> list[SourceConfig]:
        names = [s.name for s in v]
        if dups := sorted({n for n in names if names.count(n) > 1}):
            raise ValueError(f"duplicate source names {dups}")
        return v


__all__ = ["Kind", "QualityConfig", "SegmentConfig", "Selection", "SourceConfig", "SourcesFile"]
