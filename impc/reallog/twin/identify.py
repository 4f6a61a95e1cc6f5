"""One flight → a twin vehicle file (``pipeline/vehicles`` format) and its report.

What is identified (:mod:`.fit`): the thrust and torque effectiveness, the control delay
and the motor time constant, each with a block-bootstrap interval. With a weighed mass
(``mass_kg``) the linear thrust model gives each rotor's full thrust ``f_max = m g_T / n``
and the allocation scales (:mod:`.geometry`) the inertia ``J_a = f_max D_aa / g_τ,a``;
without one the twin is written for a unit mass (1 kg): every force and inertia is then
per kilogram, which flies the same (the dynamics are homogeneous in the mass) but is not
the vehicle's. Geometry: the log's ``CA_ROTOR*`` parameters where it has them (shape and
yaw coefficients; the arm length from ``geometry_vehicle``), else ``geometry_vehicle``'s X
geometry, as an assumption the report states. The IMU grade (:mod:`.imu`: Allan deviation
of the raw log's pre-arm stationary segment, else the datasheet default) and the denoiser
(:mod:`.denoiser`: the never-worse gate) are passed in by the stage and reported here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from impc.dynamics.vehicle import VehicleParams, diag_inertia
from impc.errors import LogError
from impc.io.atomic import atomic_dir
from impc.io.flight import FlightLog
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.data import fit_data, mean_thrust
from impc.reallog.twin.fit import Fit, interval
from impc.reallog.twin.geometry import (
    RotorGeometry,
    log_geometry,
    normalised_allocation,
    vehicle_geometry,
    wrench_per_unit,
)
from impc.reallog.twin.replay import fit_for_replay
from impc.sensors.noise import ImuNoiseParams
from impc.sim.vehicle_file import IMU_PRESETS, VehicleFile, load_vehicle

AXES = ("x", "y", "z")


def source_ulog(flight: FlightLog, root: Path) -> Path | None:
    """The source ULog (``metadata.source.file`` under ``root``), or None (not a ULog, or
    the file is not there)."""
    src = flight.metadata.get("source") or {}
    path = root / str(src.get("file", ""))
    if src.get("kind") != "ulog" or not path.is_file():
        return None
    return path


def log_parameters(flight: FlightLog, root: Path) -> dict[str, Any] | None:
    """The source ULog's initial parameters (:func:`source_ulog`), or None."""
    path = source_ulog(flight, root)
    if path is None:
        return None
    from pyulog import ULog

    return dict(ULog(str(path), message_name_filter_list=[]).initial_parameters)


def _geometry(cfg: TwinConfig, params: dict[str, Any] | None) -> tuple[RotorGeometry, VehicleFile]:
    base = load_vehicle(cfg.geometry_vehicle)
    where = cfg.geometry_vehicle or "the Iris (pipeline/vehicles/iris.yaml)"
    geo = None
    if params is not None and cfg.use_log_parameters:
        geo = log_geometry(params, base.airframe.arm_length_m)
    if geo is None:
        geo = vehicle_geometry(base.airframe, f"assumed: the X geometry of {where} (the log has "
                               "no CA_ROTOR parameters)")  # fmt: skip
    return geo, base


def _derived(fit: Fit, D: np.ndarray, mass_kg: float, g: float) -> dict[str, float]:
    n = 4
    f_max = mass_kg * fit.thrust_gain_m_s2 / n
    out = {
        "control_delay_s": fit.delay_s,
        "motor_time_constant_s": fit.tau_s,
        "thrust_effectiveness_m_s2": fit.thrust_gain_m_s2,
        "hover_throttle_from_fit": g / fit.thrust_gain_m_s2,
        "rotor_thrust_max_n": f_max,
    }
    for a, ax in enumerate(AXES):
        out[f"torque_effectiveness_{ax}_rad_s2"] = float(fit.torque_gain_rad_s2[a])
        out[f"torque_offset_{ax}_rad_s2"] = float(fit.torque_offset_rad_s2[a])
        out[f"inertia_{ax}{ax}_kgm2"] = (
            f_max * float(D[1 + a, 1 + a]) / float(fit.torque_gain_rad_s2[a])
        )
    return out


_UNITS = {
    "control_delay_s": "s",
    "motor_time_constant_s": "s",
    "hover_throttle_from_fit": "1",
    "thrust_effectiveness_m_s2": "m/s² per unit thrust",
    "rotor_thrust_max_n": "N",
}


def _fallbacks(
    q: dict[str, Any], value: dict[str, float], base: VehicleParams, mass: float,
    cfg: TwinConfig, not_identified: list[dict[str, str]],
) -> tuple[list[float], float, float]:  # fmt: skip
    """Inertia (3,), delay and lag of the twin: identified, or ``geometry_vehicle``'s.

    A torque axis is identified when its effectiveness and its whole interval are positive;
    a delay or lag at the top of the searched range, or whose interval spans 90 % of it, is
    not identified; neither is either when no torque axis is. What is not identified is
    marked in ``q``, listed in ``not_identified`` and taken from the geometry vehicle
    (inertia scaled to ``mass``).
    """
    J = []
    for a, ax in enumerate(AXES):
        key = f"torque_effectiveness_{ax}_rad_s2"
        ok = q[key]["value"] > 0 and (q[key]["ci"] is None or q[key]["ci"][0] > 0)
        q[key]["identified"] = q[f"inertia_{ax}{ax}_kgm2"]["identified"] = ok
        j = value[f"inertia_{ax}{ax}_kgm2"]
        if not ok:
            j = base.inertia_kgm2[a][a] * mass / base.mass_kg
            not_identified.append({"quantity": f"inertia_{ax}{ax}_kgm2",
                "why": f"the torque effectiveness about {ax} ({q[key]['value']:.3g}, interval "
                       f"{q[key]['ci']}) is not positive: the logged torque setpoint does not "
                       "explain the rate change; the twin takes the geometry vehicle's "
                       f"inertia scaled to the mass ({j:.4g})"})  # fmt: skip
        J.append(j)
    any_axis = any(q[f"torque_effectiveness_{ax}_rad_s2"]["identified"] for ax in AXES)
    out = []
    for key, top, fallback in (("control_delay_s", cfg.delay_max_s, base.control_delay_s),
                               ("motor_time_constant_s", cfg.tau_max_s,
                                base.motor_time_constant_s)):  # fmt: skip
        v, ci = q[key]["value"], q[key]["ci"]
        wide = ci is not None and ci[1] - ci[0] >= 0.9 * top
        ok = any_axis and v < 0.98 * top and not wide
        q[key]["identified"] = ok
        if not ok:
            why = (
                "at the top of the searched range" if v >= 0.98 * top
                else f"its interval {ci} spans the searched range" if wide
                else "no torque axis identified"
            )  # fmt: skip
            not_identified.append({"quantity": key, "why": f"{why} ({v:.4g} s); the twin takes "
                                   f"the geometry vehicle's {fallback:g} s"})  # fmt: skip
        out.append(v if ok else fallback)
    return J, out[0], out[1]


def identify(
    flight: FlightLog, cfg: TwinConfig, where: Path, name: str,
    params: dict[str, Any] | None = None,
    imu: tuple[ImuNoiseParams, dict[str, Any]] | None = None,
    denoiser: dict[str, Any] | None = None,
) -> tuple[VehicleFile, dict[str, Any]]:  # fmt: skip
    """The twin and its report (module docstring); ``params``: the log's PX4 parameters;
    ``imu``: the identified IMU grade and its report (:func:`.imu.identify_imu`; None: the
    datasheet default, not identified); ``denoiser``: the gate's report
    (:func:`.denoiser.denoiser_gate`; None: not judged, classic).

    Raises:
        LogError: too little in the log (:func:`.data.fit_data`), a geometry that is not a
            quadrotor, or a thrust effectiveness that cannot hover.
    """
    geo, base = _geometry(cfg, params)
    if len(geo.yaw_coeff_m) != 4:
        raise LogError(f"{len(geo.yaw_coeff_m)} rotors: the twin format is a quadrotor", where)
    data, used = fit_data(flight, cfg, where, normalised_allocation(geo))
    sparse = used["setpoint_rate_hz"] < 0.5 * used["imu_rate_hz"]
    point, reps, chosen = fit_for_replay(data, cfg, sparse, used["imu_rate_hz"])
    used["setpoints_between_samples"] = "linear interpolation" if chosen["linear"] else "held"
    used["window_imu_intervals"] = chosen["window_imu_intervals"]
    used["fit_selection"] = chosen
    g = base.airframe.gravity_m_s2
    if point.thrust_gain_m_s2 <= g:
        raise LogError(f"thrust effectiveness {point.thrust_gain_m_s2:.3g} m/s² per unit: full "
                       "throttle would not hover; the thrust setpoint does not explain the "
                       "specific force", where)  # fmt: skip
    mass = cfg.mass_kg if cfg.mass_kg is not None else 1.0
    D = wrench_per_unit(geo)
    value = _derived(point, D, mass, g)
    boot = [_derived(r, D, mass, g) for r in reps]
    quantities: dict[str, Any] = {}
    for key, v in value.items():
        unit = _UNITS.get(key, "rad/s² per unit torque" if "effectiveness" in key else
                          "rad/s²" if "offset" in key else "kg·m²")  # fmt: skip
        if key.startswith(("inertia", "rotor_thrust")) and cfg.mass_kg is None:
            unit += " per kg of mass (no mass given)"
        ci = interval(np.array([b[key] for b in boot]), cfg.bootstrap.level)
        quantities[key] = {"value": v, "ci": ci, "unit": unit}
    hover_mean = float(mean_thrust(data))
    quantities["hover_throttle_mean_setpoint"] = {"value": hover_mean, "ci": None, "unit": "1"}
    p = params or {}
    notes = {
        "geometry": geo.source,
        "thrust_model": "linear in the normalised command (rotor thrust = f_max u)"
        + (
            f"; the log's THR_MDL_FAC = {p['THR_MDL_FAC']:g}"
            if "THR_MDL_FAC" in p
            else "; THR_MDL_FAC not in the log"
        ),
        "allocation": "PX4's normalised pseudo-inverse (module impc.reallog.twin.geometry)",
        "mpc_thr_hover": p.get("MPC_THR_HOVER"),
        "neglected": "gyroscopic term ω×Jω, drag, rotor inflow; one delay and one lag for all "
        "four channels",
        "simulator_delay": "our simulator rounds the delay to its 1 ms physics step",
    }
    imu_grade, imu_report = imu or (IMU_PRESETS["epson_g365"], {
        "source": "datasheet default (epson_g365)", "why": "no raw log given"})  # fmt: skip
    gate = denoiser or {"denoiser": "classic", "candidates": [], "why": "not judged"}
    not_identified = []
    if "why" in imu_report:
        not_identified.append({"quantity": "imu noise and bias instability, biases",
                               "why": f"{imu_report['why']}: the twin carries the datasheet "
                                      "default (epson_g365)"})  # fmt: skip
    if gate["denoiser"] == "classic":
        not_identified.append({"quantity": "denoiser", "why": gate["why"]})
    if cfg.mass_kg is None:
        not_identified.append({"quantity": "mass and inertia (physical units)",
                               "why": "no mass given (vehicle.mass_kg): the twin is written for "
                                      "1 kg, every force and inertia per kilogram"})  # fmt: skip
    J, delay, tau = _fallbacks(quantities, value, base.airframe, mass, cfg, not_identified)
    air = VehicleParams(
        mass_kg=mass, inertia_kgm2=diag_inertia((J[0], J[1], J[2])),
        arm_length_m=geo.arm_length_m, arm_angle_rad=geo.arm_angle_rad,
        rotor_thrust_min_n=0.0, rotor_thrust_max_n=value["rotor_thrust_max_n"],
        yaw_moment_coeff_m=geo.yaw_moment_coeff_m, gravity_m_s2=g,
        motor_time_constant_s=tau, control_delay_s=delay,
    )  # fmt: skip
    units = "kg" if cfg.mass_kg is not None else "per kg (no mass given)"
    twin = VehicleFile(
        name=f"twin_{name}",
        description=f"identified from {name} by impc.reallog.twin ({units}); see twin.json",
        airframe=air, imu=imu_grade,
    )  # fmt: skip
    report = {
        "source": name,
        "mass_kg": cfg.mass_kg,
        "units": "physical" if cfg.mass_kg is not None else "effectiveness (unit mass)",
        "quantities": quantities,
        "used": used,
        "fit": {
            "loss": point.loss,
            "r2": dict(
                zip(("rate_x", "rate_y", "rate_z", "thrust"), map(float, point.r2), strict=True)
            ),
        },
        "bootstrap_replicates": len(reps),
        "assumptions": notes,
        "imu": {**imu_report, "vehicle_file": imu_grade.model_dump(mode="json")},
        "denoiser": gate,
        "not_identified": not_identified,
        "config": cfg.model_dump(mode="json"),
    }
    return twin, report


def write_twin(out_dir: Path, twin: VehicleFile, report: dict[str, Any]) -> None:
    """``vehicle.yaml`` and ``twin.json`` into ``out_dir``, atomically; the vehicle file is
    read back with :func:`impc.sim.vehicle_file.load_vehicle` before the rename."""
    with atomic_dir(out_dir) as tmp:
        doc = twin.model_dump(mode="json")
        (tmp / "vehicle.yaml").write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
        load_vehicle(tmp / "vehicle.yaml")
        text = json.dumps(report, indent=2, sort_keys=True, allow_nan=False) + "\n"
        (tmp / "twin.json").write_text(text, encoding="utf-8")


__all__ = ["identify", "log_parameters", "source_ulog", "write_twin"]
