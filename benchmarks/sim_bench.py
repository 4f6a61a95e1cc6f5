"""Simulator throughput: simulated flight-seconds per wall second, ours vs RotorPy.

Ours: 1 kHz SO(3) truth physics with drag, 200 Hz Epson IMU, the onboard strapdown
estimator and 50 Hz zero-order-hold control (a constant hover command, so the number is
the simulator's, not a controller's), at B = 1 and B = 256 flights. Peer: RotorPy 3
(`rotorpy.environments.Environment`), its own single-vehicle simulation at 1 kHz with its
IMU and an SE(3) hover controller, in the same run.

Run: ``python benchmarks/sim_bench.py``. Goals: ≥ 20× real time at B = 1 and ≥ 2,000
flight-seconds per wall second at B = 256.

``--span``: instead, the simulator's control step with the truth physics
(``rigid_body.step_span``) on one thread vs on numba's threads, by batch size: where
``rigid_body.PARALLEL_MIN_FLIGHTS`` should sit.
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

import numpy as np
import torch

from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario
from impc.sim.simulator import Simulator


def ours(batch: int, duration_s: float, repeats: int = 3) -> float:
    """Best flight-seconds per wall second over ``repeats`` runs."""
    vehicle = VehicleParams()
    sc = Scenario(name="bench", duration_s=duration_s, initial_euler_deg=(10.0, 10.0, 10.0))
    hover = np.tile([vehicle.hover_thrust_n, 0.0, 0.0, 0.0], (batch, 1))
    best = 0.0
    for r in range(repeats + 1):  # the first run compiles/caches the kernels
        sim = Simulator([FlightSpec(sc, i) for i in range(batch)], vehicle)
        t0 = time.perf_counter()
        while not sim.done:
            sim.estimate()
            sim.step(hover)
        wall = time.perf_counter() - t0
        if r > 0:
            best = max(best, batch * duration_s / wall)
    return best


def rotorpy_peer(duration_s: float) -> float:
    """RotorPy flight-seconds per wall second (one vehicle, 1 kHz, hover)."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.hover_traj import HoverTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    env = Environment(
        vehicle=Multirotor(quad_params),
        controller=SE3Control(quad_params),
        trajectory=HoverTraj(),
        sim_rate=1000,
    )
    t0 = time.perf_counter()
    env.run(t_final=duration_s, use_mocap=False, terminate=False, plot=False, verbose=False)
    return duration_s / (time.perf_counter() - t0)


def span_table(batches: tuple[int, ...] = (1, 4, 8, 16, 24, 32, 64, 128, 256)) -> None:
    """ms per simulator control step (:meth:`Simulator.step`, hover, the estimator between),
    the physics on one thread vs on numba's threads, by batch size.

    In the loop, as in every stage, other work runs between two physics calls, so numba's
    pool has gone to sleep and each parallel call pays its wake-up: a tight loop of
    back-to-back kernel calls would hide that. Best of two alternated 1 s flights per driver.
    """
    import numba

    from impc.sim import rigid_body as rb

    vehicle = VehicleParams()
    sc = Scenario(name="bench", duration_s=1.0, initial_euler_deg=(10.0, 10.0, 10.0))
    print(f"numba threads {numba.get_num_threads()}, layer {numba.threading_layer()}; "
          f"PARALLEL_MIN_FLIGHTS = {rb.PARALLEL_MIN_FLIGHTS}")  # fmt: skip
    print("| B | one thread ms / step | numba threads ms / step | threads / one |")
    print("|---|---|---|---|")
    default = rb.PARALLEL_MIN_FLIGHTS
    try:
        for B in batches:
            hover = np.tile([vehicle.hover_thrust_n, 0.0, 0.0, 0.0], (B, 1))
            best: dict[str, float] = {}
            for rep in range(3):  # the first compiles / loads both drivers: untimed
                for name, threshold in (("one", 10**9), ("threads", 1)):
                    rb.PARALLEL_MIN_FLIGHTS = threshold
                    sim = Simulator([FlightSpec(sc, i) for i in range(B)], vehicle)
                    steps, t0 = 0, time.perf_counter()
                    while not sim.done:
                        sim.estimate()
                        sim.step(hover)
                        steps += 1
                    ms = (time.perf_counter() - t0) / steps * 1e3
                    if rep:
                        best[name] = min(best.get(name, ms), ms)
            print(f"| {B} | {best['one']:.3f} | {best['threads']:.3f} | "
                  f"{best['threads'] / best['one']:.2f} |")  # fmt: skip
    finally:
        rb.PARALLEL_MIN_FLIGHTS = default


def main() -> None:
    """Print the comparison table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--span", action="store_true", help="step_span serial vs parallel only")
    if ap.parse_args().span:
        span_table()
        return
    torch.set_num_threads(2)
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} CPUs; python {platform.python_version()}; "
          f"date {dt.date.today().isoformat()}")  # fmt: skip
    b1 = ours(1, 10.0)
    b256 = ours(256, 2.0, repeats=2)
    peer = rotorpy_peer(5.0)
    print(f"{'simulator':<34}{'flight-s / wall-s':>20}{'vs RotorPy':>12}")
    print(f"{'ours, B = 1':<34}{b1:>20.1f}{b1 / peer:>11.1f}x")
    print(f"{'ours, B = 256':<34}{b256:>20.1f}{b256 / peer:>11.1f}x")
    print(f"{'RotorPy 3 (1 kHz, 1 vehicle)':<34}{peer:>20.1f}{1.0:>11.1f}x")
    print(f"goals: B=1 >= 20 -> {'met' if b1 >= 20 else 'NOT met'}; "
          f"B=256 >= 2000 -> {'met' if b256 >= 2000 else 'NOT met'}")  # fmt: skip


if __name__ == "__main__":
    main()
