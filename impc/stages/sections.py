"""The sections of ``pipeline/params.yaml``: one typed model per stage, plus its ``paths`` keys.

Plain pydantic models on the config layer (:mod:`impc.config`); importing this module
imports neither torch nor numba nor the simulator, so the command line builds every
``--help`` from these field descriptions at once. Each stage module re-exports its models.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, model_validator

from impc.config import StrictConfig
from impc.evaluation.names import Variant
from impc.imperative.config import RoundsConfig, TrainerConfig
from impc.ingest.sources import QualityConfig
from impc.reallog.config import EffectivenessConfig, RealAttitudeConfig, RealReplayConfig
from impc.scale.config import ExecutorConfig
from impc.sim.config import ImuSource

# --- ingest


class IngestConfig(StrictConfig):
    """Section ``ingest`` of ``params.yaml``."""

    only: list[str] = Field(
        default_factory=list, description="names of the sources to ingest; empty: all"
    )
    quality: QualityConfig = Field(default_factory=QualityConfig)
    strict: bool = Field(
        False,
        description="refuse every damaged source (as if each had strict: true in sources.yaml)",
    )


class IngestPaths(BaseModel):
    """The keys of section ``paths`` this stage uses (paths relative to the repo root)."""

    model_config = ConfigDict(extra="ignore")

    sources_file: Path = Field(description="the list of real logs, e.g. pipeline/sources.yaml")
    real_dir: Path = Field(description="output root of ingested flights, e.g. datasets/real")


# --- generate


class SplitConfig(StrictConfig):
    """Which scenarios a split flies, and how many flights of each."""

    scenarios: list[str] = Field(description="scenario names (files in paths.scenarios_dir)")
    flights_per_scenario: int = Field(ge=1, description="flights (seeds) per scenario")
    flights_of: dict[str, PositiveInt] = Field(
        default_factory=dict,
        description="per-scenario flight counts that replace flights_per_scenario "
        "(e.g. {hover: 48}: hover carries the least information on the inertia)",
    )

    @model_validator(mode="after")
    def _known_scenarios(self) -> SplitConfig:
        unknown = sorted(set(self.flights_of) - set(self.scenarios))
        if unknown:
            raise ValueError(f"flights_of names scenarios not in scenarios: {unknown}")
        return self

    def count(self, scenario: str) -> int:
        """Flights of ``scenario``."""
        return self.flights_of.get(scenario, self.flights_per_scenario)


class ControllerConfig(StrictConfig):
    """The data-collection controller: IMU+MPC with the initial-guess parameters."""

    mass_factor: float = Field(1.5, gt=0, description="believed mass = true mass × factor")
    inertia_factor: float = Field(1.5, gt=0, description="believed inertia = true × factor")
    horizon: int = Field(20, ge=1, description="MPC horizon N")
    dt_s: float = Field(0.02, gt=0, description="MPC step, s (the control period)")


class NoiseConfig(StrictConfig):
    """Simulator noise (paper §4.1); see docs/SIMULATOR.md."""

    control_noise_std: float = Field(1e-4, ge=0, description="σ added to [T, τ] at 1 kHz")
    attitude_noise_std_rad_s2: float = Field(
        8.73e-2, ge=0, description="σ of the 1 kHz angular-acceleration noise, rad/s²"
    )
    imu_unit_seed: int = Field(0, description="seed of the IMU unit (fixed turn-on bias part)")
    noise_free: bool = Field(False, description="switch every noise source off")


class GenerateConfig(StrictConfig):
    """Section ``generate`` of ``params.yaml``."""

    seed: int = Field(description="stage seed; each flight's seed derives from it")
    batch_size: int = Field(64, ge=1, description="flights simulated together")
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    train: SplitConfig
    test: SplitConfig


class GeneratePaths(BaseModel):
    """The keys of section ``paths`` this stage uses, and where it flies (``executor``)."""

    model_config = ConfigDict(extra="ignore")

    scenarios_dir: Path
    sim_dir: Path
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)


# --- train


class TrainStageConfig(StrictConfig):
    """Section ``train`` of ``params.yaml``: the trainer settings plus where the logs are."""

    data_dir: Path | None = Field(None, description="flights folder (None: <sim_dir>/train)")
    trainer: TrainerConfig = Field(default_factory=TrainerConfig)


class TrainPaths(BaseModel):
    """The keys of section ``paths`` this stage uses."""

    model_config = ConfigDict(extra="ignore")

    sim_dir: Path
    models_dir: Path


# --- train_rounds


class TrainRoundsConfig(StrictConfig):
    """Section ``train_rounds`` of ``params.yaml``."""

    rounds: RoundsConfig
    trainer: TrainerConfig = Field(default_factory=TrainerConfig)


class RoundsPaths(BaseModel):
    """The keys of section ``paths`` this stage uses, and where it flies (``executor``)."""

    model_config = ConfigDict(extra="ignore")

    scenarios_dir: Path
    models_dir: Path
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)


# --- train_real


class TrainRealConfig(StrictConfig):
    """Section ``train_real`` of ``params.yaml``."""

    sources: list[str] = Field(description="ingested sources (folders of paths.real_dir)")
    attitude_sources: list[str] = Field(
        default_factory=list,
        description="sources with /ground_truth: supervised denoiser, attitude RMSE "
        "(each must also be in sources)",
    )
    effectiveness: EffectivenessConfig = Field(default_factory=EffectivenessConfig)
    replay: RealReplayConfig = Field(default_factory=RealReplayConfig)
    attitude: RealAttitudeConfig = Field(default_factory=RealAttitudeConfig)

    @model_validator(mode="after")
    def _attitude_in_sources(self) -> TrainRealConfig:
        if extra := [s for s in self.attitude_sources if s not in self.sources]:
            raise ValueError(f"attitude_sources {extra} are not in sources")
        return self


class TrainRealPaths(BaseModel):
    """The keys of section ``paths`` this stage uses."""

    model_config = ConfigDict(extra="ignore")

    real_dir: Path
    models_dir: Path


# --- train_ppo


class PPOPaths(BaseModel):
    """The keys of section ``paths`` this stage uses."""

    model_config = ConfigDict(extra="ignore")

    models_dir: Path


# --- evaluate


class SweepConfig(StrictConfig):
    """The wind-speed sweep."""

    impulse: str = Field("impulse_10", description="template scenario of the impulse sweep")
    step: str = Field("step_10", description="template scenario of the step sweep")
    speeds_m_s: list[float] = Field(description="wind speeds flown, m/s, increasing")


class EvalConfig(StrictConfig):
    """Section ``eval`` of ``params.yaml``."""

    seed: int = Field(description="stage seed (flights are disjoint from generate's)")
    seeds_per_cell: int = Field(10, ge=1, description="flights per table cell")
    batch_size: int | None = Field(
        None,
        ge=1,
        description="flights per shard (one variant, one duration); "
        "null: a variant's flights of one duration in one shard",
    )
    variants: list[Variant] = Field(description="variants to fly (missing models are errors)")
    mass_factor: float = Field(1.5, gt=0, description="initial-guess mass = truth × factor")
    inertia_factor: float = Field(1.5, gt=0, description="initial-guess inertia = truth × factor")
    initial_cells: list[str] = Field(description="scenarios of Table 1 (initial attitude)")
    impulse_cells: list[str] = Field(description="scenarios of Table 2, impulse gusts")
    step_cells: list[str] = Field(description="scenarios of Table 2, step gusts")
    sweep: SweepConfig


class EvalPaths(BaseModel):
    """The keys of section ``paths`` this stage uses, and where it flies (``executor``)."""

    model_config = ConfigDict(extra="ignore")

    scenarios_dir: Path
    models_dir: Path
    reports_dir: Path
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)


# --- evaluate_rotorpy


class DrydenConfig(StrictConfig):
    """Dryden turbulence cells (RotorPy's ``DrydenGust``)."""

    template: str = Field("hover", description="scenario the turbulence is added to")
    sigmas: list[float] = Field(description="RotorPy DrydenGust sig_wind per cell (its units)")
    altitude_m: float = Field(10.0, gt=0, description="operating altitude of the length scales, m")


class EvalRotorPyConfig(StrictConfig):
    """Section ``eval_rotorpy`` of ``params.yaml``."""

    seed: int = Field(description="stage seed (same as eval.seed: the same flight seeds)")
    seeds_per_cell: int = Field(10, ge=1, description="flights per table cell")
    variants: list[Variant] = Field(description="variants to fly (missing models are errors)")
    mass_factor: float = Field(1.5, gt=0, description="initial-guess mass = truth × factor")
    inertia_factor: float = Field(1.5, gt=0, description="initial-guess inertia = truth × factor")
    airframes: list[str] = Field(description="iris (ours, mapped) and/or hummingbird (RotorPy's)")
    imu: ImuSource = Field(ImuSource.ROTORPY, description="rotorpy (its Imu, Epson grade) | epson")
    initial_cells: list[str] = Field(description="scenarios of Table 1 (initial attitude)")
    impulse_cells: list[str] = Field(description="impulse gusts (a RotorPy wind object)")
    step_cells: list[str] = Field(description="step gusts (a RotorPy wind object)")
    dryden: DrydenConfig


class RotorPyPaths(BaseModel):
    """The keys of section ``paths`` this stage uses."""

    model_config = ConfigDict(extra="ignore")

    scenarios_dir: Path
    models_dir: Path
    reports_dir: Path
    rotorpy_dir: Path
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)


__all__ = [
    "ControllerConfig",
    "DrydenConfig",
    "EvalConfig",
    "EvalPaths",
    "EvalRotorPyConfig",
    "GenerateConfig",
    "GeneratePaths",
    "IngestConfig",
    "IngestPaths",
    "NoiseConfig",
    "PPOPaths",
    "RotorPyPaths",
    "RoundsPaths",
    "SplitConfig",
    "SweepConfig",
    "TrainPaths",
    "TrainRealConfig",
    "TrainRealPaths",
    "TrainRoundsConfig",
    "TrainStageConfig",
]
