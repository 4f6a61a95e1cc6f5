"""Benchmark: the code-path pins of ``impc/runtime.py`` (pinned) vs the host's own choice
(``IMPC_PIN_CPU=0``), on the same work in one run.

Work, each in a fresh child process per setting, the settings interleaved, ``--reps`` times:

* ``generate``: the generate stage on a short plan (3 flights of a 1 s 20° tilt: numba
  rigid-body and iLQR kernels, IMU model);
* ``train``: the train stage (mpc_plus, replay objective, the smoke params' 30 iterations)
  on those flights (torch: ATen, MKL);
* ``ppo_forward``: 200 forward passes of the PPO policy network on 512 observations.

A first, untimed pass per setting compiles numba's kernels into the cache (``--no-warm``
skips it when the cache already holds both targets). Times are wall
seconds of the stage's ``run`` (median over reps). Run: ``python benchmarks/pin_bench.py``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = {"pinned": {}, "unpinned": {"IMPC_PIN_CPU": "0"}}


def smoke_workdir(work: Path, trainer: dict[str, Any] | None = None) -> Path:
    """A fresh ``work`` folder: one 1 s 20° tilt scenario, 2 train and 1 test flights of it,
    the smoke params (``trainer`` overrides ``train.trainer``); also the code-path test's."""
    shutil.rmtree(work, ignore_errors=True)
    (work / "scenarios").mkdir(parents=True)
    scen = {"name": "tilt_short", "duration_s": 1.0, "initial_euler_deg": [20, 20, 20]}
    (work / "scenarios" / "tilt_short.yaml").write_text(yaml.safe_dump(scen))
    p = yaml.safe_load((ROOT / "pipeline" / "params-smoke.yaml").read_text())
    p["paths"] |= {"scenarios_dir": "scenarios", "sim_dir": "sim", "models_dir": "models"}
    if p["paths"].get("vehicle_file"):  # the repository's vehicle, not one beside the work
        p["paths"]["vehicle_file"] = str(ROOT / p["paths"]["vehicle_file"])
    p["generate"]["train"] = {"scenarios": ["tilt_short"], "flights_per_scenario": 2}
    p["generate"]["test"] = {"scenarios": ["tilt_short"], "flights_per_scenario": 1}
    if trainer:
        p["train"]["trainer"] |= trainer
    (work / "params.yaml").write_text(yaml.safe_dump(p, sort_keys=False))
    return work


def child(work: Path) -> dict[str, float]:
    """Time the three pieces of work in this process (its environment picks the pins)."""
    import impc  # noqa: F401  (first: the pins, unless IMPC_PIN_CPU=0)

    # isort: split
    import numpy as np
    import torch

    from impc.baselines.ppo import PPOTrainConfig
    from impc.baselines.ppo_env import OBS_SIZE
    from impc.baselines.ppo_store import build_policy
    from impc.stages import generate, train

    os.chdir(work)
    params = work / "params.yaml"
    gcfg, gpaths = generate.load_config(params)
    t0 = time.perf_counter()
    generate.run(gcfg, gpaths)
    t1 = time.perf_counter()
    tcfg, tpaths = train.load_config(params)
    train.run(tcfg, tpaths)
    t2 = time.perf_counter()
    ppo = PPOTrainConfig()
    policy = build_policy(ppo.env, ppo.net_arch, ppo.log_std_init)
    obs = torch.from_numpy(np.random.default_rng(1).uniform(-3, 3, (512, OBS_SIZE)).astype("f4"))
    with torch.no_grad():
        t3 = time.perf_counter()
        for _ in range(200):
            policy.get_distribution(obs)
        t4 = time.perf_counter()
    return {"generate": t1 - t0, "train": t2 - t1, "ppo_forward": t4 - t3}


def _run_child(setting: str, base: Path) -> dict[str, float]:
    env = {k: v for k, v in os.environ.items() if k != "IMPC_PIN_CPU"} | SETTINGS[setting]
    env["PYTHONPATH"] = str(ROOT)
    work = smoke_workdir(base / setting / "work")
    res = subprocess.run([sys.executable, __file__, "--child", str(work)], env=env,
                         capture_output=True, text=True, check=True)  # fmt: skip
    out: dict[str, float] = json.loads(res.stdout.strip().splitlines()[-1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--no-warm", action="store_true", help="skip the compile pass (warm cache)")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        print(json.dumps(child(args.child)))
        return
    load = os.getloadavg()
    print(f"# pin benchmark, {datetime.datetime.now().isoformat(timespec='seconds')}")
    print(f"# {platform.node()}, {platform.machine()}, {os.cpu_count()} cpus, "
          f"load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")  # fmt: skip
    times: dict[str, list[dict[str, float]]] = {s: [] for s in SETTINGS}
    with tempfile.TemporaryDirectory() as tmp:
        for s in SETTINGS if not args.no_warm else ():  # compile numba's kernels per target
            _run_child(s, Path(tmp))
        for _ in range(args.reps):
            for s in SETTINGS:
                times[s].append(_run_child(s, Path(tmp)))
    print(f"{'work':<12} {'pinned s':>9} {'unpinned s':>11} {'pinned/unpinned':>16}")
    for key in ("generate", "train", "ppo_forward"):
        p = statistics.median(t[key] for t in times["pinned"])
        u = statistics.median(t[key] for t in times["unpinned"])
        print(f"{key:<12} {p:9.2f} {u:11.2f} {p / u:16.2f}")
    load = os.getloadavg()
    print(f"# load after {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


if __name__ == "__main__":
    main()
