"""The sections of ``pipeline/params.yaml``: one typed model per stage, ``paths`` and the loaders.

Command, DVC stage, params section and stage module share one name (``train_ppo``: command
``train-ppo``, stage ``train_ppo``, section ``train_ppo``, module ``impc.stages.train_ppo``).
Every stage reads its section with :func:`load_stage` (its model, :class:`Paths` and the
``executor`` section); no stage defines a paths model or a loader of its own. Plain pydantic
models on the config layer (:mod:`impc.config`); importing this module imports neither torch
nor numba nor the simulator, so the command line builds every ``--help`` from these field
descriptions at once.
"""

from __future__ import annotations

from pathlib import Path
from typing import TypeVar

from pydantic import BaseModel, Field, PositiveFloat, PositiveInt, model_validator

from impc.baselines.config import PPOTrainConfig
from impc.config import StrictConfig, describe_fields, load_section, read_yaml
from impc.errors import ConfigError
from impc.estimation.ahrs.config import AhrsConfig
from impc.evaluation.names import Variant
from impc.imperative.config import RoundsConfig, TrainerConfig
from impc.ingest.sources import QualityConfig
from impc.reallog.config import EffectivenessConfig, RealAttitudeConfig, RealReplayConfig
from impc.reallog.twin.config import TwinConfig
from impc.scale.config import ExecutorConfig
from impc.sim.config import ImuSource, NoiseConfig

C = TypeVar("C", bound=BaseModel)

PATHS = "paths"
EXECUTOR = "executor"

# --- paths and executor: the top-level sections every stage shares


class Paths(StrictConfig):
    """Section ``paths`` of ``params.yaml`` (relative to the repo root), every key of it.

    A key left out of a params file is the repo's layout (the default). ``executor`` is not
    a key of ``paths``: :func:`load_paths` fills it from the top-level section ``executor``
    (where a stage flies its shards; docs/SCALE.md).
    """

    scenarios_dir: Path = Field(Path("pipeline/scenarios"), description="scenario YAML files")
    sources_file: Path = Field(Path("pipeline/sources.yaml"), description="the real logs")
    samples_dir: Path = Field(Path("datasets/samples"), description="the sample real logs")
    vehicle_file: Path | None = Field(
        None,
        description="the vehicle generate, train_rounds, train_ppo, eval and eval_rotorpy fly "
        "(impc/sim/vehicle_file.py); null: the Iris in code (= pipeline/vehicles/iris.yaml; "
        "dvc.yaml needs a file)",
    )
    sim_dir: Path = Field(Path("datasets/sim"), description="generate's flights")
    real_dir: Path = Field(Path("datasets/real"), description="ingested real flights")
    models_dir: Path = Field(Path("datasets/models"), description="trained models")
    reports_dir: Path = Field(Path("datasets/reports"), description="eval's report")
    rotorpy_dir: Path = Field(
        Path("datasets/rotorpy"), description="eval_rotorpy (runs/), report_rotorpy (report/)"
    )
    twin_dir: Path = Field(
        Path("datasets/twin"), description="eval_twin: the controllers flown on twin NAME (NAME/)"
    )
    executor: ExecutorConfig = Field(
        default_factory=ExecutorConfig, description="from section executor (not a paths key)"
    )

    @property
    def rotorpy_runs_dir(self) -> Path:
        """Stage ``eval_rotorpy``'s output: RotorPy's flights."""
        return self.rotorpy_dir / "runs"

    @property
    def rotorpy_report_dir(self) -> Path:
        """Stage ``report_rotorpy``'s output: RotorPy beside ours."""
        return self.rotorpy_dir / "report"


def load_executor(params: Path) -> ExecutorConfig:
    """Section ``executor`` of ``params`` (absent: local, today's single-process path)."""
    if EXECUTOR not in read_yaml(params):
        return ExecutorConfig()
    return load_section(ExecutorConfig, params, EXECUTOR)


def load_paths(params: Path) -> Paths:
    """Section ``paths`` of ``params``, with ``executor`` from the section of that name."""
    paths = load_section(Paths, params, PATHS)
    if EXECUTOR in paths.model_fields_set:
        raise ConfigError(f"unknown config key '{PATHS}.{EXECUTOR}'", params)
    return paths.model_copy(update={EXECUTOR: load_executor(params)})


def config_keys_help(sections: tuple[tuple[str, str], ...]) -> str:
    """The ``--help`` epilog of a command: every key of its (model name, params section)."""
    parts = []
    for model, section in sections:
        keys = describe_fields(globals()[model]).splitlines()
        parts.append(f"Config keys (section {section!r} of --params; override with "
                     "--set KEY=VALUE):\n\n" + "\n\n".join(keys))  # fmt: skip
    return "\n\n".join(parts)


def load_stage(
    model: type[C], params: Path, section: str, overrides: list[str] | None = None
) -> tuple[C, Paths]:
    """A stage's config: its ``section`` (after ``--set`` overrides) and :class:`Paths`."""
    return load_section(model, params, section, overrides), load_paths(params)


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


class GenerateConfig(StrictConfig):
    """Section ``generate`` of ``params.yaml``."""

    seed: int = Field(description="stage seed; each flight's seed derives from it")
    batch_size: int = Field(64, ge=1, description="flights simulated together")
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    train: SplitConfig
    test: SplitConfig


# --- train


class TrainStageConfig(StrictConfig):
    """Section ``train`` of ``params.yaml``: the trainer settings plus where the logs are."""

    data_dir: Path | None = Field(None, description="flights folder (None: <sim_dir>/train)")
    trainer: TrainerConfig = Field(default_factory=TrainerConfig)


# --- train_rounds


class TrainRoundsConfig(StrictConfig):
    """Section ``train_rounds`` of ``params.yaml``."""

    rounds: RoundsConfig
    trainer: TrainerConfig = Field(default_factory=TrainerConfig)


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


# --- train_twin


class TwinVehicleConfig(StrictConfig):
    """What the user measures of a vehicle: its mass and (where the log has no geometry)
    the vehicle file whose X geometry is assumed."""

    mass_kg: float | None = Field(
        None, gt=0, description="weighed mass, kg (null: the twin stays in effectiveness units)"
    )
    geometry_file: Path | None = Field(
        None, description="vehicle file of the assumed geometry (null: the Iris)"
    )


class EvalTwinConfig(StrictConfig):
    """Section ``eval_twin`` of ``params.yaml``: the controllers flown on an identified twin."""

    seed: int = Field(description="stage seed (the cells' flights, as in eval)")
    seeds_per_cell: int = Field(10, ge=1, description="flights per cell")
    batch_size: int | None = Field(None, ge=1, description="flights per shard (null: one)")
    nominal_file: Path | None = Field(
        None, description="the vehicle IMU+MPC believes without identification (null: the Iris)"
    )
    initial_cells: list[str] = Field(description="scenarios of the initial-attitude cells")
    impulse_cells: list[str] = Field(description="scenarios of the impulse-gust cells")
    step_cells: list[str] = Field(description="scenarios of the step-gust cells")


class TrainTwinConfig(StrictConfig):
    """Section ``train_twin`` of ``params.yaml``."""

    vehicle: TwinVehicleConfig = Field(
        default_factory=TwinVehicleConfig,
        description="the vehicle of a log not named in sources (--set vehicle.mass_kg=1.2)",
    )
    sources: dict[str, TwinVehicleConfig] = Field(
        default_factory=dict,
        description="ingested logs with setpoints (dvc foreach) and their vehicles",
    )
    fit: TwinConfig = Field(default_factory=TwinConfig)

    def vehicle_of(self, name: str) -> TwinVehicleConfig:
        """The vehicle of source ``name`` (``vehicle`` where sources does not name it)."""
        return self.sources.get(name, self.vehicle)


# --- train_ppo: PPOTrainConfig (impc.baselines.config)


# --- eval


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
    belief_factors: list[PositiveFloat] = Field(
        default_factory=list,
        description="believed mass and inertia (x truth) IMU+MPC is flown with in the cells "
        "where iMPC is worse (the control gap's cause, docs/EVALUATION.md); empty: not flown",
    )
    ahrs: AhrsConfig = Field(
        default_factory=AhrsConfig,
        description="gains of the Madgwick, Mahony and Fusion rows (docs/ESTIMATORS.md)",
    )


# --- eval_rotorpy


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


__all__ = [
    "EXECUTOR",
    "PATHS",
    "ControllerConfig",
    "DrydenConfig",
    "EvalConfig",
    "EvalRotorPyConfig",
    "EvalTwinConfig",
    "GenerateConfig",
    "IngestConfig",
    "NoiseConfig",
    "PPOTrainConfig",
    "Paths",
    "SplitConfig",
    "SweepConfig",
    "TrainRealConfig",
    "TrainRoundsConfig",
    "TrainStageConfig",
    "TrainTwinConfig",
    "TwinVehicleConfig",
    "config_keys_help",
    "load_executor",
    "load_paths",
    "load_stage",
]
