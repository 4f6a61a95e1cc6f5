"""Closed loop in RotorPy: our 50 Hz controllers and estimators on RotorPy's vehicle.

Per 50 Hz control period the controller sees the onboard estimate, returns ``[T, τ]``; it is
handed to RotorPy as ``cmd_ctbm`` (collective thrust and body moments: RotorPy allocates
them to rotor speeds, clips them to its limits and lags them by ``tau_m``) and held; RotorPy's
dynamics are stepped at 1 kHz (:class:`~impc.rotorpy.physics.RotorPyPhysics`) in the
flight's wind (:mod:`impc.rotorpy.wind`); the IMU (:mod:`impc.rotorpy.imu`) samples
the truth at 200 Hz and feeds the estimator. A flight whose tilt exceeds 60° or that reaches
the ground is lost and frozen, as in our simulator.

Not carried over from our simulator, on purpose (RotorPy is the independent model): our
input noise and 1 kHz attitude noise, our drag equation and its centre-of-pressure torque.
:class:`RotorPyPlant` is a :class:`~impc.sim.plant.Plant`: :func:`fly_rotorpy` flies it with
our one loop (:func:`~impc.sim.loop.fly_plant`) and returns our
:class:`~impc.sim.plant.SimResult`, so every metric and figure of the evaluation applies
unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

import numpy as np
import numpy.typing as npt
import torch

from impc.arrays import F64
from impc.dynamics.state import GRAVITY_M_S2
from impc.rotorpy.imu import epson_model, imu_bank
from impc.rotorpy.physics import RotorPyPhysics, hover_state
from impc.rotorpy.rng import LegacyStream, stream_seed
from impc.rotorpy.vehicle import ROTORPY_GRAVITY_M_S2, Airframe
from impc.rotorpy.wind import GustWind, RotorPyWind, sample_wind
from impc.sim.config import FlightSpec, ImuSource, SimConfig
from impc.sim.loop import fly_plant
from impc.sim.plant import Controller, EstimatorFactory, PlantFactory, SimResult
from impc.sim.simulator import initial_state

WindFactory = Callable[[FlightSpec], RotorPyWind]
"""Builds a flight's RotorPy wind object (default: its scenario's gust, :class:`GustWind`)."""


def scenario_wind(flight: FlightSpec) -> RotorPyWind:
    """The flight's scenario wind (impulse, step, constant or none) as a RotorPy wind."""
    sc = flight.scenario
    return GustWind(sc.wind.profile(), sc.initial_euler_rad[2], sc.duration_s)


@contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """torch intra-op threads = ``n`` inside the block (RotorPy's small tensor ops run ~5×
    slower on two contended threads than on one)."""
    saved = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(saved)


def _to_ours(s: F64) -> F64:
    """RotorPy states (..., 20) → our truth layout (..., 13) [r, v, q_wxyz, ω]."""
    q = s[..., 6:10]
    return np.concatenate((s[..., 0:6], q[..., 3:4], q[..., 0:3], s[..., 10:13]), -1)


def _aero_wrench(s: F64, vdot: F64, wdot: F64, af: Airframe) -> F64:
    """What RotorPy's aerodynamics added: force in W (…, 3) and torque in B (…, 3).

    The total force and moment (from v̇, ω̇) less gravity, rotor thrust and rotor moments.
    """
    p = af.quad_params
    J = np.array(
        [
            [p["Ixx"], p["Ixy"], p["Ixz"]],
            [p["Ixy"], p["Iyy"], p["Iyz"]],
            [p["Ixz"], p["Iyz"], p["Izz"]],
        ]
    )
    x, y, z, w = (s[..., 6 + i] for i in range(4))
    b3 = np.stack((2 * (x * z + y * w), 2 * (y * z - x * w), 1 - 2 * (x * x + y * y)), -1)
    f_rot = p["k_eta"] * s[..., 16:20] ** 2  # (…, 4)
    force = p["mass"] * (vdot + np.array([0.0, 0.0, ROTORPY_GRAVITY_M_S2]))
    force -= f_rot.sum(-1, keepdims=True) * b3
    pos = np.array([np.asarray(r) for r in p["rotor_pos"].values()])  # (4, 3)
    tau_rot = np.stack(
        (
            f_rot @ pos[:, 1],
            -(f_rot @ pos[:, 0]),
            (p["k_m"] * s[..., 16:20] ** 2) @ np.asarray(p["rotor_directions"], dtype=np.float64),
        ),
        -1,
    )
    omega = s[..., 10:13]
    torque = wdot @ J.T + np.cross(omega, omega @ J.T) - tau_rot
    return np.concatenate((force, torque), -1)


class RotorPyPlant:
    """RotorPy's vehicle as a :class:`~impc.sim.plant.Plant`: its dynamics at 1 kHz in the
    flights' winds, its IMU (or ours) at 200 Hz; the command goes to it as ``cmd_ctbm``.

    Args:
        flights: the flights (one duration).
        duration_s: their duration, s.
        af: the airframe (RotorPy parameters; its ``vehicle`` is only described).
        cfg: rates, IMU noise, IMU unit (our input and attitude noise and drag: not used).
        imu: RotorPy's IMU at Epson grade, or our Epson model (:mod:`impc.rotorpy.imu`).
        wind: builds each flight's RotorPy wind object (drawn from stream 3 of its seed).
    """

    logs_seen_estimate = True
    gravity_m_s2 = GRAVITY_M_S2  # the estimator's standard gravity, not RotorPy's 9.81

    def __init__(
        self,
        flights: Sequence[FlightSpec],
        duration_s: float,
        af: Airframe,
        cfg: SimConfig,
        imu: ImuSource = ImuSource.ROTORPY,
        wind: WindFactory = scenario_wind,
    ) -> None:
        B, dt = len(flights), cfg.physics_dt_s
        self.af, self.cfg = af, cfg
        n_ctrl = round(duration_s * cfg.control_rate_hz)
        n_imu = n_ctrl * cfg.imu_per_control
        n_phys = n_imu * cfg.steps_per_imu
        self.state = np.stack([initial_state(f.scenario) for f in flights])  # [r, v, q_wxyz, ω]
        seeds = [f.seed for f in flights]
        self.winds = np.stack(
            [sample_wind(wind(f), LegacyStream(stream_seed(f.seed, 3)), n_phys, dt)
             for f in flights]
        )  # (B, n_phys, 3)  # fmt: skip
        ours = epson_model(seeds, cfg.imu, cfg.imu_unit_seed, cfg.imu_rate_hz, cfg.noise_free)
        self.sensors = imu_bank(imu, ours, seeds)
        self.gyro_cov, self.accel_cov = self.sensors.gyro_cov, self.sensors.accel_cov
        self.rec = np.empty((B, n_imu + 1, 20))
        self.acc = np.empty((B, n_imu + 1, 6))
        self.hover = np.array([af.quad_params["mass"] * ROTORPY_GRAVITY_M_S2, 0.0, 0.0, 0.0])
        self.phys: RotorPyPhysics | None = None

    @contextmanager
    def running(self) -> Iterator[None]:
        """One torch thread, and RotorPy's vehicles built at rest at the initial states."""
        with torch_threads(1):
            s0 = self.state
            q_xyzw = np.concatenate((s0[:, 7:10], s0[:, 6:7]), -1)
            qp = self.af.quad_params
            self.phys = RotorPyPhysics(qp, hover_state(s0[:, 0:3], q_xyzw, qp))
            s, vd, wd = self.phys.sample()
            self.rec[:, 0], self.acc[:, 0] = s, np.concatenate((vd, wd), -1)
            yield

    def command(self, wrench_cmd: F64) -> F64:
        """The wrench as is (RotorPy allocates and clips it to its rotor speeds)."""
        return wrench_cmd.copy()

    def advance(self, k: int, u: F64, alive: npt.NDArray[np.bool_]) -> tuple[F64, F64, F64]:
        """Hold ``u`` as ``cmd_ctbm`` for a period of RK4 steps; the IMU samples the truth."""
        phys, cfg = self.phys, self.cfg
        if phys is None:
            raise RuntimeError("advance: outside running()")
        n_sub, n_rec, dt = cfg.steps_per_imu, cfg.imu_per_control, cfg.physics_dt_s
        rec, acc = self.rec, self.acc
        phys.command(u[:, 0], u[:, 1:4])
        frozen = phys.s.numpy().copy()
        for j in range(n_rec):
            for i in range(n_sub):
                phys.step(dt, self.winds[:, (k * n_rec + j) * n_sub + i])
            phys.freeze(~alive, frozen)
            s, vd, wd = phys.sample()
            i_rec = k * n_rec + j + 1
            rec[:, i_rec], acc[:, i_rec] = s, np.concatenate((vd, wd), -1)
        sl = slice(k * n_rec + 1, (k + 1) * n_rec + 1)
        g, a = self.sensors.measure(
            rec[:, sl, 6:10], rec[:, sl, 10:13], acc[:, sl, 0:3], acc[:, sl, 3:6]
        )
        truth = _to_ours(rec[:, sl])
        self.state = truth[:, -1]
        return truth, g, a

    def disturbance(self, n_imu: int, lost: npt.NDArray[np.bool_]) -> F64:
        """What RotorPy's aerodynamics added (lost flights: 0 where not finite)."""
        s = slice(1, n_imu + 1)
        dist = _aero_wrench(self.rec[:, s], self.acc[:, s, 0:3], self.acc[:, s, 3:6], self.af)
        dist[lost] = np.where(np.isfinite(dist[lost]), dist[lost], 0.0)
        return dist


def rotorpy_plant(
    af: Airframe, cfg: SimConfig, imu: ImuSource = ImuSource.ROTORPY,
    wind: WindFactory = scenario_wind,
) -> PlantFactory:  # fmt: skip
    """The :class:`RotorPyPlant` factory of airframe ``af``."""
    return lambda flights, duration_s: RotorPyPlant(flights, duration_s, af, cfg, imu, wind)


def fly_rotorpy(
    flights: Sequence[FlightSpec],
    controller: Controller,
    af: Airframe,
    config: SimConfig | None = None,
    imu: ImuSource = ImuSource.ROTORPY,
    estimator: EstimatorFactory | None = None,
    wind: WindFactory = scenario_wind,
    progress: Callable[[int], None] | None = None,
) -> SimResult:
    """Fly ``flights`` together in RotorPy under ``controller`` and record them
    (:func:`~impc.sim.loop.fly_plant` with a :class:`RotorPyPlant`; arguments as there)."""
    cfg = config or SimConfig()
    return fly_plant(flights, rotorpy_plant(af, cfg, imu, wind), controller, cfg, estimator,
                     progress)  # fmt: skip


__all__ = [
    "RotorPyPlant",
    "WindFactory",
    "fly_rotorpy",
    "rotorpy_plant",
    "scenario_wind",
    "torch_threads",
]
