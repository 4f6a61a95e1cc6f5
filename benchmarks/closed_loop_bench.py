"""Benchmark: the per-call cost of the closed loop's two hot spots, before vs after (issue 18).

1. **The MPC controller.** ``MPCController`` (the packed hover problem: later calls of a
   batch rewrite the state into the numba kernel's arrays) vs the same controller through
   ``MPC.forward`` at every call (what it was: checks, hover reference, ``build_problem``,
   pack). Both fly the same closed loop (our simulator, 20° start, a step gust) and their
   actions are compared bit for bit; per call = the flight's controller time / calls.
2. **RotorPy's IMU.** ``RotorPyImuBank.measure`` (RotorPy's equation vectorised over flights
   and samples) vs RotorPy's ``Imu.measurement`` called per sample inside each flight's
   stream (what it was): B flights × 4 samples per call (one control period), outputs
   compared bit for bit.

Run: ``python benchmarks/closed_loop_bench.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import argparse
import datetime as dt
import os
import platform
import time
from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from impc.arrays import F64
from impc.control.closed_loop import MPCController
from impc.control.mpc import MPC
from impc.dynamics.vehicle import VehicleParams
from impc.rotorpy.imu import RotorPyImuBank, epson_model
from impc.sensors.noise import ImuNoiseParams
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario, WindSpec
from impc.sim.simulator import fly
from impc.sim.wind import WindKind

TRUTH = VehicleParams()
SCENARIO = Scenario(name="bench", duration_s=2.0, initial_euler_deg=(20.0, 20.0, 20.0),
                    wind=WindSpec(kind=WindKind.STEP, speed_m_s=15.0, start_s=0.5,
                                  duration_s=1.0))  # fmt: skip


class ModuleController:
    """Every call through ``MPC.forward`` (the controller before the packed path)."""

    def __init__(self, vehicle: VehicleParams) -> None:
        self.mpc = MPC(vehicle)
        self.mass_kg = torch.tensor(vehicle.mass_kg, dtype=torch.float64)
        self.inertia_kgm2 = torch.tensor(vehicle.inertia_kgm2, dtype=torch.float64)

    def reset(self, batch: int) -> None:
        self.mpc.reset()

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        with torch.no_grad():
            return self.mpc(x_est.to(torch.float64), self.mass_kg, self.inertia_kgm2).first_action


class Timed:
    """A controller whose calls are timed."""

    def __init__(self, inner: Callable[[float, Tensor], Tensor]) -> None:
        self.inner, self.seconds, self.calls = inner, 0.0, 0

    def reset(self, batch: int) -> None:
        self.inner.reset(batch)  # type: ignore[attr-defined]

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        t = time.perf_counter()
        out = self.inner(t_s, x_est)
        self.seconds += time.perf_counter() - t
        self.calls += 1
        return out


def controller_row(batch: int, reps: int, show: bool = True) -> None:
    flights = [FlightSpec(SCENARIO, 10 + i) for i in range(batch)]
    believed = TRUTH.scaled(1.5, 1.5)
    per_call: dict[str, list[float]] = {"module": [], "packed": []}
    controls: dict[str, F64] = {}
    for _ in range(reps):
        for name, ctl in (("module", ModuleController(believed)),
                          ("packed", MPCController(believed))):  # fmt: skip
            timed = Timed(ctl)
            controls[name] = fly(flights, timed, TRUTH).control
            per_call[name].append(timed.seconds / timed.calls)
    same = bool(np.array_equal(controls["module"], controls["packed"]))
    m, p = (float(np.median(per_call[k])) * 1e3 for k in ("module", "packed"))
    if show:
        row = f"| MPC controller call, B = {batch} | {m:.3f} ms | {p:.3f} ms | {m / p:.2f}x"
        print(f"{row} | {same} |")


def imu_row(batch: int, calls: int) -> None:
    seeds = list(range(batch))
    model = epson_model(seeds, ImuNoiseParams(), unit_seed=7, rate_hz=200.0)
    bank, ref = RotorPyImuBank(model, seeds), RotorPyImuBank(model, seeds)
    rng = np.random.default_rng(0)
    q = rng.normal(size=(batch, 4, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    truth = (q, *(rng.normal(size=(batch, 4, 3)) for _ in range(3)))
    t_ours = t_ref = 0.0
    same = True
    for _ in range(calls):
        t = time.perf_counter()
        g, a = bank.measure(*truth)
        t_ours += time.perf_counter() - t
        t = time.perf_counter()
        g_r, a_r = np.empty_like(g), np.empty_like(a)
        for b, (imu, stream) in enumerate(zip(ref.imus, ref.streams, strict=True)):
            with stream.active():
                for k in range(4):
                    state = {"q": q[b, k], "w": truth[1][b, k]}
                    m = imu.measurement(state, {"vdot": truth[2][b, k], "wdot": truth[3][b, k]})
                    g_r[b, k], a_r[b, k] = m["gyro"], m["accel"]
        t_ref += time.perf_counter() - t
        same = same and np.array_equal(g, g_r) and np.array_equal(a, a_r)
    r, o = t_ref / calls * 1e3, t_ours / calls * 1e3
    print(f"| RotorPy IMU, {batch} flights x 4 samples | {r:.3f} ms | {o:.3f} ms | "
          f"{r / o:.1f}x | {same} |")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a smoke run")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; python "
          f"{platform.python_version()}; date {dt.date.today().isoformat()}; "
          f"load {os.getloadavg()[0]:.1f}")  # fmt: skip
    print("| what | before | after | before / after | same bits |\n|---|---|---|---|---|")
    reps = 1 if args.quick else 3
    controller_row(1, 1, show=False)  # numba compile and caches
    for batch in (1, 4, 64):
        controller_row(batch, reps)
    for batch in (50, 350):
        imu_row(batch, 5 if args.quick else 50)
    print(f"load at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
