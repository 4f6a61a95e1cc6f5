"""generate on Ray: flights per second, local vs an embedded Ray with 1 and 2 workers.

The stage itself (:func:`impc.stages.generate.run`, IMU+MPC in the loop, horizon 20, the
pipeline's 5 s scenarios) flies the same plan three times in one run: ``executor`` local,
Ray with 1 worker, Ray with 2 workers (``address: null``, ``embedded_cpus`` 1 and 2), and
checks that the three outputs are the same bytes. Then, on a warm 1-worker Ray: the overhead
per shard (a task that returns a shard's worth of results without flying), a worker's time
per flight (flying; flying + scoring + encoding, which Ray workers do), the driver's serial
work per flight (local path: metrics + FlightLog + MCAP write; Ray path: storing the encoded
files), a worker's peak memory, and the number of workers at which the driver saturates.
Run: ``python benchmarks/scale_bench.py`` (defaults: 9 flights in 5 shards).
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
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

from impc.control.mpc import MPCConfig
from impc.dynamics.vehicle import VehicleParams
from impc.io.writer import write_flight
from impc.metrics.flight import flight_metrics
from impc.scale.config import ExecutorConfig
from impc.scale.executor import LocalExecutor, open_executor
from impc.scale.jobs import EncodeBatch, EncodedFlight, MPCBatch, fly_encode_batch, fly_mpc_batch
from impc.sim.config import FlightSpec, SimConfig
from impc.sim.recording import flight_log
from impc.sim.scenario import load_scenario
from impc.sim.simulator import SimResult
from impc.stages import generate
from impc.stages.sections import Paths

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ["tilt_10", "tilt_20", "impulse_10", "step_10"]


def _config(per_scenario: int, batch: int) -> generate.GenerateConfig:
    return generate.GenerateConfig.model_validate({
        "seed": 2025, "batch_size": batch, "controller": {"horizon": 20},
        "train": {"scenarios": SCENARIOS, "flights_per_scenario": per_scenario},
        "test": {"scenarios": ["hover"], "flights_per_scenario": 1},
    })  # fmt: skip


def _digest(root: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode() + p.read_bytes())
    return h.hexdigest()


def _zeros_like_shard(job: tuple[SimResult, int]) -> SimResult:
    """A shard's worth of results (the template's arrays) without flying: pure overhead."""
    res, _ = job
    return SimResult(**{k: np.copy(v) for k, v in res.__dict__.items()})


def _fly_and_measure(job: EncodeBatch) -> tuple[float, float, int, list[EncodedFlight]]:
    """Fly a shard, then fly and encode it (what a Ray worker does in generate):
    (flying s, flying + scoring + encoding s, peak RSS of this worker in bytes, flights)."""
    t0 = time.perf_counter()
    fly_mpc_batch(job.batch)
    t1 = time.perf_counter()
    flown = fly_encode_batch(job)
    t2 = time.perf_counter()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    return t1 - t0, t2 - t1, rss, flown


def main() -> None:
    """Print the tables."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--flights-per-scenario", type=int, default=2)
    ap.add_argument("--batch-size", type=int, default=2)
    args = ap.parse_args()
    print(f"machine: {platform.platform()}, {os.cpu_count()} CPUs; python "
          f"{platform.python_version()}; {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC; "
          f"load {os.getloadavg()[0]:.1f}")  # fmt: skip
    cfg = _config(args.flights_per_scenario, args.batch_size)
    plan = generate.plan(cfg, ROOT / "pipeline" / "scenarios")
    n, shards = len(plan), len(generate.shards(plan, cfg.batch_size))
    print(f"plan: {n} flights of 5 s, {shards} shards of <= {cfg.batch_size}; IMU+MPC N=20")
    runs = {
        "local": ExecutorConfig(),
        "ray, 1 worker": ExecutorConfig(kind="ray", address=None, embedded_cpus=1),
        "ray, 2 workers": ExecutorConfig(kind="ray", address=None, embedded_cpus=2),
    }
    digests, rates = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'executor':<16}{'wall (s)':>10}{'flights/s':>11}{'vs local':>10}")
        for name, ex in runs.items():
            paths = Paths(scenarios_dir=ROOT / "pipeline" / "scenarios",
                          sim_dir=Path(tmp) / name, executor=ex)  # fmt: skip
            t0 = time.perf_counter()
            generate.run(cfg, paths, flights=plan)
            wall = time.perf_counter() - t0
            rates[name] = n / wall
            digests[name] = _digest(Path(tmp) / name)
            print(f"{name:<16}{wall:>10.1f}{rates[name]:>11.3f}"
                  f"{rates[name] / rates['local']:>9.2f}x")  # fmt: skip
        print(f"same bytes in all three: {'yes' if len(set(digests.values())) == 1 else 'NO'}")
        per_flight_mb = sum(p.stat().st_size for p in (Path(tmp) / "local").rglob("*")
                            if p.is_file()) / n / 1e6  # fmt: skip
    print(f"output per flight (MCAP + metadata + index share): {per_flight_mb:.3f} MB")

    # Shard anatomy on one worker, warm: flying, overhead, driver work, memory.
    truth = VehicleParams()
    sim = SimConfig()
    specs = tuple(FlightSpec(load_scenario(ROOT / "pipeline" / "scenarios" / f"{s}.yaml"), i)
                  for i, s in enumerate(SCENARIOS[: cfg.batch_size]))  # fmt: skip
    job = MPCBatch(specs, truth.scaled(1.5, 1.5), MPCConfig(horizon=20), truth, sim)
    ejob = EncodeBatch(job, tuple({"seed": f.seed} for f in specs))
    t_connect = time.perf_counter()
    with open_executor(ExecutorConfig(kind="ray", address=None, embedded_cpus=1)) as ex:
        t_connect = time.perf_counter() - t_connect
        t0 = time.perf_counter()
        (first,) = ex.map(_fly_and_measure, [ejob])
        t_first = time.perf_counter() - t0
        (warm,) = ex.map(_fly_and_measure, [ejob])
        res = fly_mpc_batch(job)
        k = 20
        t0 = time.perf_counter()
        list(ex.map(_zeros_like_shard, [(res, i) for i in range(k)]))
        overhead = (time.perf_counter() - t0) / k
    shard_mb = sum(v.nbytes for v in res.__dict__.values() if isinstance(v, np.ndarray)) / 1e6
    enc_mb = sum(len(b) for e in warm[3] for b in e.files.values()) / 1e6
    t_local = time.perf_counter()
    next(LocalExecutor().map(fly_mpc_batch, [job]))
    t_local = time.perf_counter() - t_local
    nf = len(specs)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        for i, f in enumerate(specs):
            flight_metrics(res, i)
            write_flight(Path(tmp) / f"f{i}", flight_log(res, i, {"seed": f.seed}))
        driver_local = (time.perf_counter() - t0) / nf
        t0 = time.perf_counter()
        for i, e in enumerate(warm[3]):
            d = Path(tmp) / f"g{i}"
            d.mkdir()
            for name, data in e.files.items():
                (d / name).write_bytes(data)
        driver_ray = (time.perf_counter() - t0) / nf
    print(f"ray start (embedded, 1 CPU): {t_connect:.1f} s; first shard incl. worker start "
          f"{t_first:.1f} s (flying {first[0]:.1f} s)")  # fmt: skip
    print(f"flying per flight: Ray worker {warm[0] / nf:.2f} s, this process {t_local / nf:.2f} s")
    print(f"Ray worker per flight, flying + scoring + encoding: {warm[1] / nf:.2f} s")
    print(f"overhead per shard ({nf} flights, {shard_mb:.2f} MB as SimResult, "
          f"{enc_mb:.2f} MB encoded): {1e3 * overhead:.1f} ms")  # fmt: skip
    print(f"driver per flight, local path (metrics + FlightLog + MCAP write): "
          f"{1e3 * driver_local:.0f} ms")  # fmt: skip
    print(f"driver per flight, Ray path (store the encoded files): {1e3 * driver_ray:.1f} ms")
    print(f"worker peak RSS: {warm[2] / 2**20:.0f} MiB")
    sat = (warm[1] / nf) / (driver_ray + overhead / nf)
    print(f"the driver saturates at ~{sat:.0f} workers (worker per flight / driver per flight)")


if __name__ == "__main__":
    main()
