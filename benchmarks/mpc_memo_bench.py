"""Closed-loop flights with and without the MPC's per-call caches, in one run (issue 18).

``MPC.forward`` keeps its config constants per (dtype, device, B) and the closed loop's
repeated inertia inverse and mixer solve come from a one-entry memo
(``impc/control/memo.py``). This script flies the same batches (4 flights of 5 s: tilt 20,
impulse 20, step 15, tilt 10; then one tilt 15 flight) with the caches on and forced off
(the memo bypassed, the constants rebuilt at every call), interleaved ``--reps`` times,
and prints the CPU time of each (process time: less sensitive than wall time to other
work on shared cores), the ratio, and whether the flights are the same bytes.

Run: ``python benchmarks/mpc_memo_bench.py [--reps 3]``.
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import argparse
import datetime as dt
import hashlib
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

import impc.control.model as model_mod
import impc.control.problem as problem_mod
from impc.control.closed_loop import MPCController
from impc.control.mpc import MPC, MPCConfig
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.scenario import load_scenario
from impc.sim.simulator import fly
from impc.sim.vehicle_file import load_vehicle

ROOT = Path(__file__).resolve().parents[1] / "pipeline"
BATCHES = ((("tilt_20", "impulse_20", "step_15", "tilt_10"), (1, 2, 3, 4)), (("tilt_15",), (9,)))


def _fly_all() -> tuple[str, float]:
    """(sha256 of every flight's arrays, CPU seconds)."""
    vf = load_vehicle(ROOT / "vehicles" / "iris.yaml")
    guess = vf.airframe.scaled(1.5, 1.5)
    h, cpu = hashlib.sha256(), 0.0
    for names, seeds in BATCHES:
        specs = [FlightSpec(load_scenario(ROOT / "scenarios" / f"{n}.yaml"), s)
                 for n, s in zip(names, seeds, strict=True)]  # fmt: skip
        t0 = time.process_time()
        res = fly(specs, MPCController(guess, MPCConfig()), vf.airframe, SimConfig(imu=vf.imu))
        cpu += time.process_time() - t0
        for f in ("gt_state", "gyro_rad_s", "accel_m_s2", "estimate", "control", "lost"):
            h.update(np.ascontiguousarray(getattr(res, f)).tobytes())
    return h.hexdigest()[:16], cpu


def _caches(on: bool) -> None:
    """Switch the memo and the per-call constants on or off."""
    import torch

    memo_inv, memo_solve = _MEMOS
    model_mod._inverse = memo_inv if on else torch.linalg.inv  # type: ignore[assignment]
    problem_mod._mixer_solve = memo_solve if on else problem_mod._solve_mixer  # type: ignore[assignment]
    MPC._constants_for = _CONSTANTS if on else _rebuilt  # type: ignore[method-assign]


_MEMOS = (model_mod._inverse, problem_mod._mixer_solve)
_CONSTANTS = MPC._constants_for


def _rebuilt(self: MPC, B: int, dtype: object, device: object) -> object:
    self._constants.clear()
    return _CONSTANTS(self, B, dtype, device)  # type: ignore[arg-type]


def main() -> None:
    """Interleave both settings and print the comparison."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs, load "
          f"{os.getloadavg()[0]:.1f}; {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC")  # fmt: skip
    _fly_all()  # numba's cache load and first compile stay out of the timings
    times: dict[bool, list[float]] = {True: [], False: []}
    hashes: dict[bool, set[str]] = {True: set(), False: set()}
    for _ in range(args.reps):
        for on in (False, True):
            _caches(on)
            digest, cpu = _fly_all()
            times[on].append(cpu)
            hashes[on].add(digest)
    off, on_ = statistics.median(times[False]), statistics.median(times[True])
    print(f"caches off: {off:.3f} s CPU (median of {args.reps}: "
          f"{', '.join(f'{t:.3f}' for t in times[False])})")  # fmt: skip
    print(f"caches on:  {on_:.3f} s CPU ({', '.join(f'{t:.3f}' for t in times[True])})")
    print(
        f"on / off = {on_ / off:.3f}; same bytes: {hashes[True] == hashes[False]} "
        f"({sorted(hashes[True] | hashes[False])}); load after {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
