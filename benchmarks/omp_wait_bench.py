"""Training iteration time with OpenMP's idle threads spinning vs sleeping (issue 18).

torch's CPU build runs its intra-op pool on OpenMP; by default (``OMP_WAIT_POLICY`` unset:
libgomp spins a while, then sleeps) an idle pool thread spins before it sleeps. On cores
shared with another process the spinning threads take the time slices the next small
operation needs. ``impc/runtime.py`` sets ``OMP_WAIT_POLICY=PASSIVE``; this script measures
what that costs or saves, here and now, on the same data in one run.

Each (variant, policy) runs in its own child process (the policy is read when OpenMP
starts): ``train(...)`` for ``--warmup`` iterations, then ``--iterations`` timed ones, on
``<sim>/train``. The load average is printed beside each figure: run it once on idle cores and
once beside other work to see both sides.

Run: ``python benchmarks/omp_wait_bench.py [--sim datasets/sim] [--iterations 10]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

_CHILD = """
import json, os, sys, time
import impc  # sets the pins, OMP_WAIT_POLICY=PASSIVE among them, unless the variable is set
if sys.argv[5] == "unset":
    os.environ.pop("OMP_WAIT_POLICY")  # libgomp's default: spin for a while, then sleep
from impc.imperative.config import TrainerConfig
from impc.imperative.dataset import load_steps
from impc.imperative.trainer import train
sim, variant, warmup, iterations = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
data = load_steps(sim + "/train", need_truth=True)
cfg = TrainerConfig(variant=variant, iterations=warmup + iterations, network_steps_per_batch=4096)
state = train(data, cfg, until=warmup)
t0 = time.perf_counter()
train(data, cfg, state=state)
print(json.dumps({"ms_per_it": (time.perf_counter() - t0) / iterations * 1e3}))
"""


def _time(sim: Path, variant: str, policy: str, warmup: int, iterations: int) -> float:
    """Milliseconds per training iteration in a child process with ``OMP_WAIT_POLICY=policy``."""
    env = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE" if policy == "unset" else policy}
    args = [str(sim), variant, str(warmup), str(iterations), policy]
    out = subprocess.run([sys.executable, "-c", _CHILD, *args], env=env, check=True,
                         capture_output=True, text=True).stdout  # fmt: skip
    return float(json.loads(out.strip().splitlines()[-1])["ms_per_it"])


def main() -> None:
    """Time both policies per variant and print the ratio."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--sim", type=Path, default=Path("datasets/sim"))
    ap.add_argument("--variants", nargs="+", default=["impc", "mpc_plus"])
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--iterations", type=int, default=10)
    args = ap.parse_args()
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; "
          f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC")  # fmt: skip
    for variant in args.variants:
        times = {}
        for policy in ("unset", "PASSIVE"):
            load = os.getloadavg()[0]
            times[policy] = _time(args.sim, variant, policy, args.warmup, args.iterations)
            print(f"{variant} OMP_WAIT_POLICY={policy}: {times[policy]:.0f} ms/iteration "
                  f"(load {load:.1f} before, {os.getloadavg()[0]:.1f} after)")  # fmt: skip
        print(f"{variant}: unset / PASSIVE = {times['unset'] / times['PASSIVE']:.2f}")


if __name__ == "__main__":
    main()
