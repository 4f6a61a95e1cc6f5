"""Flight scenarios: initial attitude, wind profile and duration (``pipeline/scenarios/*.yaml``).

A scenario file is YAML with exactly the fields of :class:`Scenario`; unknown keys, wrong
types and impossible values are one-line :class:`~impc.errors.ConfigError`\\ s naming the file.
"""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import Field, field_validator

from impc.config import StrictConfig, read_yaml, validate
from impc.errors import ConfigError
from impc.sim.wind import WindDirection, WindKind, WindProfile


class WindSpec(StrictConfig):
    """Wind profile of a scenario (see :class:`impc.sim.wind.WindProfile`)."""

    kind: WindKind = Field(WindKind.NONE, description="none | constant | impulse | step")
    speed_m_s: float = Field(0.0, ge=0.0, description="wind speed, m/s")
    start_s: float = Field(0.0, ge=0.0, description="onset time, s")
    duration_s: float = Field(0.0, ge=0.0, description="how long the gust lasts, s")
    direction: WindDirection = Field(
        WindDirection.AGAINST_HEADING, description="against_heading | along_heading"
    )

    def profile(self) -> WindProfile:
        """The simulator's wind profile."""
        return WindProfile(self.kind, self.speed_m_s, self.start_s, self.duration_s, self.direction)


class Scenario(StrictConfig):
    """One flight scenario.

    The desired attitude is level with zero yaw (hover), the paper's attitude-regulation task.
    """

    name: str = Field(description="scenario name, used in flight ids and reports")
    duration_s: float = Field(3.0, gt=0.0, le=600.0, description="flight duration, s")
    initial_euler_deg: tuple[float, float, float] = Field(
        (0.0, 0.0, 0.0), description="initial roll, pitch, yaw (3-2-1), degrees"
    )
    initial_position_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 10.0), description="initial position in W (ENU), m"
    )
    wind: WindSpec = Field(WindSpec(), description="wind profile")

    @field_validator("initial_euler_deg")
    @classmethod
    def _attitude_in_range(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(a) for a in v) or abs(v[1]) >= 90.0:
            raise ValueError("initial pitch must be finite and within (-90, 90) degrees")
        return v

    @property
    def initial_euler_rad(self) -> tuple[float, float, float]:
        """Initial attitude in radians."""
        r, p, y = (math.radians(a) for a in self.initial_euler_deg)
        return (r, p, y)


def load_scenario(path: Path) -> Scenario:
    """Read one scenario YAML file; errors are one line naming the file and the key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("scenario file not found", path)
    data = read_yaml(path)
    data.setdefault("name", path.stem)
    return validate(Scenario, data, path, kind="scenario")


def load_scenarios(folder: Path, names: list[str] | None = None) -> list[Scenario]:
    """All ``*.yaml`` scenarios of ``folder`` sorted by name, or the named ones in order."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError("scenario folder not found", folder)
    if names is None:
        return [load_scenario(p) for p in sorted(folder.glob("*.yaml"))]
    return [load_scenario(folder / f"{n}.yaml") for n in names]


__all__ = ["Scenario", "WindSpec", "load_scenario", "load_scenarios"]
