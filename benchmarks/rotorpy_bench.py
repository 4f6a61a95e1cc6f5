"""RotorPy physics speed: RotorPy's own integrator vs our fixed-step RK4 on its statedot.

Holds a hover command on RotorPy's model of our Iris at 1 kHz and reports simulated seconds
per wall second for: RotorPy's ``Multirotor.step`` (scipy ``solve_ivp``, its default RK45,
one vehicle), and :class:`impc.rotorpy.physics.RotorPyPhysics` (our RK4 on
``BatchedMultirotor.statedot``) at B = 1, 110 and 550 vehicles (one airframe's evaluation
batch is 550: 5 variants × 11 cells × 10 seeds).

Run: ``python benchmarks/rotorpy_bench.py [--seconds 0.5]``.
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


def main() -> None:
    """Print the table."""
    from rotorpy.vehicles.multirotor import Multirotor

    from impc.rotorpy.physics import RotorPyPhysics, hover_state
    from impc.rotorpy.plant import torch_threads
    from impc.rotorpy.vehicle import ROTORPY_GRAVITY_M_S2, airframe

    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=0.5, help="simulated seconds per case")
    sim_s = ap.parse_args().seconds
    n = round(sim_s * 1000)
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; python "
          f"{platform.python_version()}; date {dt.date.today().isoformat()}; "
          f"load {os.getloadavg()[0]:.1f}")  # fmt: skip
    qp = airframe("iris").quad_params
    hover_n = qp["mass"] * ROTORPY_GRAVITY_M_S2
    ref = Multirotor(qp, control_abstraction="cmd_ctbm")
    s0 = hover_state(np.array([[0.0, 0.0, 10.0]]), np.array([[0.0, 0.0, 0.0, 1.0]]), qp)[0]
    st = {"x": s0[0:3], "v": s0[3:6], "q": s0[6:10], "w": s0[10:13], "wind": np.zeros(3),
          "rotor_speeds": s0[16:20]}  # fmt: skip
    t = time.perf_counter()
    for _ in range(n):
        st = ref.step(st, {"cmd_thrust": hover_n, "cmd_moment": np.zeros(3)}, 1e-3)
    rows = [("RotorPy Multirotor.step (solve_ivp RK45)", 1, sim_s / (time.perf_counter() - t))]
    with torch_threads(1):
        for B in (1, 110, 550):
            s = hover_state(np.tile([0.0, 0.0, 10.0], (B, 1)), np.tile([0.0, 0, 0, 1], (B, 1)), qp)
            phys = RotorPyPhysics(qp, s)
            wind = np.zeros((B, 3))
            t = time.perf_counter()
            for _ in range(n):
                phys.step(1e-3, wind)
            rows.append(("ours: RK4 on BatchedMultirotor.statedot", B,
                         B * sim_s / (time.perf_counter() - t)))  # fmt: skip
    print("| integrator | B | vehicle-s / wall-s |\n|---|---|---|")
    for name, B, rate in rows:
        print(f"| {name} | {B} | {rate:.2f} |")


if __name__ == "__main__":
    main()
