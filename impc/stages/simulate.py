"""``impc-pipeline simulate``: fly one scenario closed loop, print its metrics, plot it.

The quick look at the simulator: the built-in default is 20° on all three Euler angles,
then hover, under the geometric PD controller (``--controller mpc`` flies the MPC).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import torch

from impc.control.pd import PDAttitudeController
from impc.dynamics.rotation import quat_to_euler
from impc.dynamics.vehicle import VehicleParams
from impc.metrics.attitude import AttitudeMetrics
from impc.metrics.flight import flight_metrics
from impc.report.figures import attitude_response
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import Scenario, load_scenario
from impc.sim.simulator import Controller, SimResult, fly
from impc.sim.vehicle_file import load_vehicle

DEFAULT_SCENARIO = Scenario(name="tilt_20", duration_s=3.0, initial_euler_deg=(20.0, 20.0, 20.0))


class ControllerKind(StrEnum):
    """Controllers ``simulate`` can fly."""

    PD = "pd"
    MPC = "mpc"


@dataclass(frozen=True)
class SimulateResult:
    """What ``simulate`` measured and wrote."""

    scenario: Scenario
    metrics: AttitudeMetrics
    figure: Path
    sim: SimResult


def make_controller(kind: ControllerKind, vehicle: VehicleParams) -> Controller:
    """The controller of ``kind`` for the (believed) ``vehicle``."""
    if kind is ControllerKind.MPC:
        from impc.control.closed_loop import MPCController

        return MPCController(vehicle)
    return PDAttitudeController(vehicle)


def run(
    scenario: Scenario | Path | None = None,
    seed: int = 0,
    controller: ControllerKind = ControllerKind.PD,
    figure: Path = Path("simulate.png"),
    noise_free: bool = False,
    vehicle_file: Path | None = None,
) -> SimulateResult:
    """Fly ``scenario`` (default: 20° on all axes, then hover) once and plot it.

    The vehicle is ``vehicle_file``'s (:mod:`impc.sim.vehicle_file`; default: the Iris).
    """
    sc = load_scenario(scenario) if isinstance(scenario, Path) else scenario or DEFAULT_SCENARIO
    vf = load_vehicle(vehicle_file)
    vehicle, sim_cfg = vf.airframe, SimConfig(noise_free=noise_free, imu=vf.imu)
    sim = fly([FlightSpec(sc, seed)], make_controller(controller, vehicle), vehicle, sim_cfg)
    m = flight_metrics(sim, 0)
    t_s = sim.t_gt_ns / 1e9
    euler = np.degrees(quat_to_euler(torch.from_numpy(sim.gt_state[0, :, 6:10])).numpy())
    attitude_response(
        t_s, euler, figure, f"{sc.name}: {controller.value.upper()}, seed {seed}",
        euler_est_deg=np.degrees(sim.estimate[0, :, 3:6]), t_est_s=sim.t_ctrl_ns / 1e9,
        settling_time_s=m.settling_time_s,
    )  # fmt: skip
    return SimulateResult(sc, m, figure, sim)


def summary_table(res: SimulateResult, kind: ControllerKind, seed: int) -> Any:
    """The flight's metrics as a rich table (what ``impc-pipeline simulate`` prints)."""
    from rich.table import Table

    m = res.metrics
    table = Table(title=f"{res.scenario.name} ({kind.value}, seed {seed})")
    for col in ("ST (s)", "RMSE (°)", "RMSE after ST (°)", "SSE (°)", "IMU (1e-3 rad)", "lost"):
        table.add_column(col, justify="right")
    table.add_row(
        f"{m.settling_time_s:.3f}", f"{m.rmse_deg:.3f}", f"{m.rmse_after_settle_deg:.3f}",
        f"{m.sse_deg:.3f}", f"{1e3 * m.imu_rmse_rad:.2f}", str(m.lost_control),
    )  # fmt: skip
    return table


__all__ = ["DEFAULT_SCENARIO", "ControllerKind", "SimulateResult", "run", "summary_table"]
