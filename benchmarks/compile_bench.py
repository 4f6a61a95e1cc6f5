"""Compile time of the numba kernels a bare clone compiles on first use (an empty cache).

Run: ``python benchmarks/compile_bench.py`` (``PYTHONPATH=<another clone>`` for its code).
In one process with a new, empty numba cache folder: short closed-loop MPC flights at
B = 1 and 40 (the serial and threaded solve and physics, the strapdown: what ``generate``
compiles), then, with ``--adjoint``, an IMPLICIT gradient at B = 1 and 8. Prints the wall
time and each kernel's compile time (inclusive: a kernel's includes the callees it compiled).
"""

from __future__ import annotations

import argparse
import collections
import os
import platform
import tempfile
import time

os.environ["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="impc-compile-bench-")
# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # isort: skip
import torch
from numba.core import event

from impc.control import MPC, MPCConfig
from impc.control.closed_loop import MPCController
from impc.dynamics.vehicle import VehicleParams
from impc.sim.config import FlightSpec
from impc.sim.scenario import Scenario
from impc.sim.simulator import fly


class _Recorder(event.Listener):  # type: ignore[misc]
    """Seconds spent compiling, per kernel (nested compiles counted in each caller too)."""

    def __init__(self) -> None:
        self.seconds: collections.defaultdict[str, float] = collections.defaultdict(float)
        self._starts: list[float] = []

    def on_start(self, ev: event.Event) -> None:
        self._starts.append(time.perf_counter())

    def on_end(self, ev: event.Event) -> None:
        f = ev.data["dispatcher"].py_func
        self.seconds[f"{f.__module__}.{f.__qualname__}"] += time.perf_counter() - self._starts.pop()


def main() -> None:
    """Compile from an empty cache and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--adjoint", action="store_true", help="also the implicit backward")
    ap.add_argument("--top", type=int, default=12, help="kernels listed")
    args = ap.parse_args()
    rec = _Recorder()
    event.register("numba:compile", rec)
    vehicle = VehicleParams()
    scenario = Scenario(name="bench", duration_s=0.1, initial_euler_deg=(10.0, 10.0, 10.0))
    t0 = time.perf_counter()
    for B in (1, 40):
        fly([FlightSpec(scenario, i) for i in range(B)], MPCController(vehicle), vehicle)
    fly_s = time.perf_counter() - t0
    adjoint_s = 0.0
    if args.adjoint:
        mpc = MPC(vehicle, MPCConfig(warm_start=False))
        t1 = time.perf_counter()
        for B in (1, 8):
            x = torch.zeros(B, 12, dtype=torch.float64)
            x[:, 3] = 0.3
            m = torch.tensor(vehicle.mass_kg, dtype=torch.float64, requires_grad=True)
            J = torch.tensor(vehicle.inertia_kgm2, dtype=torch.float64, requires_grad=True)
            mpc(x, m, J).x.square().sum().backward()
        adjoint_s = time.perf_counter() - t1
    stamp = time.strftime("%Y-%m-%d %H:%M", time.gmtime())
    code = os.path.dirname(impc.__file__)
    print(f"# compile_bench {stamp} UTC, {platform.machine()} {os.cpu_count()} cpus, code {code}")
    extra = f"; implicit gradient B = 1, 8: {adjoint_s:.1f} s" if args.adjoint else ""
    print(f"closed-loop flights B = 1, 40 from an empty cache: {fly_s:.1f} s{extra}")
    print("| kernel | compile s (inclusive) |")
    print("|---|---|")
    for name, s in sorted(rec.seconds.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"| `{name}` | {s:.2f} |")


if __name__ == "__main__":
    main()
