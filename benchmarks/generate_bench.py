"""generate's throughput: flight-seconds per wall second with the MPC in the loop.

IMU+MPC at the initial guess (the data-collection controller of the generate stage), 3 s
flights from 15°, at B = 1 and B = 64 flights per batch, plus the cost of logging them
(FlightLog conversion + MCAP write). Run: ``python benchmarks/generate_bench.py``.
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import datetime as dt
import os
import platform
import tempfile
import time
from pathlib import Path

import torch

from impc.control.closed_loop import MPCController
from impc.dynamics.vehicle import VehicleParams
from impc.io.writer import write_flight
from impc.sim.config import FlightSpec
from impc.sim.recording import flight_log
from impc.sim.scenario import Scenario
from impc.sim.simulator import fly


def run(batch: int, duration_s: float = 3.0) -> tuple[float, float]:
    """(flight-s per wall-s flying, flight-s per wall-s flying + logging)."""
    truth = VehicleParams()
    guess = truth.scaled(1.5, 1.5)
    sc = Scenario(name="b", duration_s=duration_s, initial_euler_deg=(15.0, 15.0, 15.0))
    specs = [FlightSpec(sc, i) for i in range(batch)]
    t0 = time.perf_counter()
    sim = fly(specs, MPCController(guess), truth)
    t_fly = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t1 = time.perf_counter()
        for i in range(batch):
            write_flight(Path(tmp) / f"f{i}", flight_log(sim, i, {"seed": i}))
        t_log = time.perf_counter() - t1
    total = batch * duration_s
    return total / t_fly, total / (t_fly + t_log)


def main() -> None:
    """Print the table."""
    torch.set_num_threads(2)
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; python "
          f"{platform.python_version()}; date {dt.date.today().isoformat()}")  # fmt: skip
    run(1, 0.2)  # compile the kernels
    print(f"{'batch':>6}{'fly (flight-s/s)':>20}{'fly + log (flight-s/s)':>26}")
    for b in (1, 64):
        f, fl = run(b)
        print(f"{b:>6}{f:>20.2f}{fl:>26.2f}")


if __name__ == "__main__":
    main()
