"""Stage ``train_twin``: a twin of the vehicle of one ingested log (issue 15).

``impc-pipeline train-twin --data datasets/real/NAME`` identifies the thrust and torque
effectiveness jointly with the control delay and the motor lag, the inertia given the
mass (``sources.NAME`` or ``vehicle`` of section ``train_twin``), with bootstrap intervals
(:mod:`impc.reallog.twin`), and writes atomically ``<models_dir>/twin/NAME/vehicle.yaml``
(the ``pipeline/vehicles`` format: ``generate``/``simulate``/``eval`` can fly it) and
``twin.json`` (per quantity: value, interval, unit; what part of the log was used; the
assumptions; what could not be identified and why). The IMU grade comes from the Allan
deviation of the raw ULog's pre-arm stationary segment (:mod:`impc.reallog.twin.imu`, else
the datasheet default, said so); the denoiser from the never-worse gate over train_real's
held-out attitude RMSE (``<models_dir>/effectiveness``, :mod:`impc.reallog.twin.denoiser`;
a DVC dependency of this stage). A log with too little is a one-line
error and nothing is written. Same config and log → the same bytes (seeded bootstrap).
"""

from __future__ import annotations

from pathlib import Path

from impc.io.reader import read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_IMU
from impc.reallog.twin.denoiser import denoiser_gate
from impc.reallog.twin.identify import identify, log_parameters, source_ulog, write_twin
from impc.reallog.twin.imu import identify_imu, read_raw_imu
from impc.stages.sections import Paths, TrainTwinConfig, load_stage

SECTION = "train_twin"
OUT_NAME = "twin"
DENOISER_DIR = "effectiveness"
"""train_real's output folder under ``models_dir`` (its ``OUT_NAME``; stages do not import
stages, a test checks the two agree)."""


def load_config(params: Path, overrides: list[str] | None = None) -> tuple[TrainTwinConfig, Paths]:
    """Section ``train_twin`` (with overrides) and :class:`Paths`."""
    return load_stage(TrainTwinConfig, params, SECTION, overrides)


def run(cfg: TrainTwinConfig, paths: Paths, data: Path, root: Path = Path()) -> Path:
    """Identify the twin of the ingested flight folder ``data``; return the output folder.

    Args:
        cfg: section ``train_twin``.
        paths: section ``paths`` (``models_dir``).
        data: an ingested flight folder (its name names the twin).
        root: the repository root the log's ``source.file`` is relative to (the ULog's
            parameters: rotor geometry, MPC_THR_HOVER, THR_MDL_FAC).

    Raises:
        LogError: no /imu or /control, or too little to identify (one line, nothing
            written).
    """
    name = Path(data).resolve().name
    flight = read_flight(data, require=(TOPIC_IMU, TOPIC_CONTROL))
    veh = cfg.vehicle_of(name)
    fit = cfg.fit.model_copy(update={"mass_kg": veh.mass_kg, "geometry_vehicle": veh.geometry_file})
    params = log_parameters(flight, root) if fit.use_log_parameters else None
    ulog = source_ulog(flight, root)
    raw = read_raw_imu(ulog) if ulog is not None else None
    imu = identify_imu(raw, fit.imu, "the source is not a ULog in reach (metadata.source.file)")
    gate = denoiser_gate(paths.models_dir / DENOISER_DIR, name)
    twin, report = identify(flight, fit, Path(data), name, params, imu, gate)
    out = paths.models_dir / OUT_NAME / name
    write_twin(out, twin, report)
    return out


__all__ = ["DENOISER_DIR", "OUT_NAME", "SECTION", "TrainTwinConfig", "load_config", "run"]
