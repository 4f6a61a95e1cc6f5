"""Stage ``train --variant effectiveness``: fit a real log's control effectiveness (replay).

Real PX4 logs carry normalised thrust and torque setpoints whose physical scales are unknown
(ingest records that). This stage fits the gains from normalised thrust to specific force
and from normalised torque to angular acceleration per axis, by least squares on the logged
control and IMU (the replay objective in closed form), on the first part of the flight, and
reports the one-step prediction errors on the held-out last part against the initial guess.
Reads section ``train_real`` and ``paths``; writes ``<models_dir>/effectiveness/<source>.json``.
"""

from __future__ import annotations

import json
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from impc.io.atomic import atomic_dir
from impc.io.reader import read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_IMU
from impc.learn.effectiveness import EffectivenessConfig, fit_report, steps_from_log
from impc.stages.config import StageConfig, load_section

OUT_NAME = "effectiveness"


class TrainRealConfig(StageConfig):
    """Section ``train_real`` of ``params.yaml``."""

    sources: list[str] = Field(description="ingested sources (folders of paths.real_dir)")
    effectiveness: EffectivenessConfig = Field(default_factory=EffectivenessConfig)


class TrainRealPaths(BaseModel):
    """The keys of section ``paths`` this stage uses."""

    model_config = ConfigDict(extra="ignore")

    real_dir: Path
    models_dir: Path


def load_config(
    params: Path, overrides: list[str] | None = None
) -> tuple[TrainRealConfig, TrainRealPaths]:
    """Sections ``train_real`` (with overrides) and ``paths``."""
    return (
        load_section(TrainRealConfig, params, "train_real", overrides),
        load_section(TrainRealPaths, params, "paths"),
    )


def run(cfg: TrainRealConfig, paths: TrainRealPaths) -> dict[str, dict[str, object]]:
    """Fit every source; write one JSON report per source atomically; return the reports."""
    reports = {}
    for name in cfg.sources:
        flight = read_flight(paths.real_dir / name, require=(TOPIC_IMU, TOPIC_CONTROL))
        reports[name] = fit_report(steps_from_log(flight), cfg.effectiveness)
    with atomic_dir(paths.models_dir / OUT_NAME) as out:
        for name, rep in reports.items():
            text = json.dumps(rep, indent=2, sort_keys=True) + "\n"
            (out / f"{name}.json").write_text(text, encoding="utf-8")
    return reports


__all__ = ["TrainRealConfig", "TrainRealPaths", "load_config", "run"]
