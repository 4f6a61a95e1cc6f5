"""Training benchmark: Table-3-like recovery (replay), throughput per objective, time to 1 %.

Usage: ``python benchmarks/train_bench.py [SIM_TRAIN_DIR] [--bilevel-iters N] [--no-table]
[--no-rounds] [--stop-at-1pct]``. The trainer settings are ``train.trainer`` of
``pipeline/params.yaml`` (the pipeline's), the rounds ``train_rounds``. Time to 1 % is the
first iteration whose mass error is within 1 %; for the on-policy rounds (the bi-level
objective, whose mass oscillates while the learning rate is high) also the time after which
every later round stays within it. Prints the machine and date first. Uses 2 threads.
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import argparse
import datetime
import os
import platform
import time
from pathlib import Path
from typing import Any

import torch
import yaml

from impc.dynamics.vehicle import VehicleParams
from impc.imperative.dataset import StepData, load_steps
from impc.imperative.rounds import RoundsConfig, train_rounds
from impc.imperative.trainer import TrainerConfig, TrainState, train
from impc.sim.config import NoiseConfig, SimConfig
from impc.sim.scenario import load_scenarios

PARAMS = Path("pipeline/params.yaml")

SCENARIO_OF_ANGLE = {0: "hover", 10: "tilt_10", 15: "tilt_15", 20: "tilt_20"}


def _subset(data: StepData, scenario: str) -> StepData:
    keep = [i for i, n in enumerate(data.names) if f"_{scenario}_" in f"_{n}_"]
    mask = torch.isin(data.flight, torch.tensor(keep))
    return data.subset(torch.nonzero(mask).squeeze(-1))


class _ReachedError(Exception):
    """Raised by the progress hook to stop a run once the mass is within 1 %."""

    def __init__(self, row: dict[str, float], done: int) -> None:
        super().__init__("mass within 1 %")
        self.row, self.done = row, done


def _row(
    cfg: TrainerConfig, data: StepData, stop_at_1pct: bool = False
) -> tuple[dict[str, float], float, float | None, int]:
    """Final row, wall s, s to 1 % mass (None: never), iterations run."""
    t0 = time.perf_counter()
    reached: list[float] = []

    def tick(done: int, total: int, row: dict[str, float]) -> None:
        if not reached and abs(row.get("mass_err", 1.0)) <= 0.01:
            reached.append(time.perf_counter() - t0)
            if stop_at_1pct:
                raise _ReachedError(row, done)

    try:
        state = train(data, cfg, progress=tick)
        last, done = state.curves[-1], cfg.iterations
    except _ReachedError as hit:
        last, done = hit.row, hit.done
    return last, time.perf_counter() - t0, reached[0] if reached else None, done


def _params() -> dict[str, Any]:
    doc: dict[str, Any] = yaml.safe_load(PARAMS.read_text(encoding="utf-8"))
    return doc


def _rounds(factor: float) -> None:
    doc = _params()
    sec = doc["train_rounds"]
    init = {"initial_mass_factor": factor, "initial_inertia_factor": factor}
    cfg, tc = RoundsConfig(**sec["rounds"]), TrainerConfig(**sec["trainer"] | init)
    scenarios = load_scenarios(Path(doc["paths"]["scenarios_dir"]), cfg.scenarios)
    sim = SimConfig(**NoiseConfig(**doc["generate"]["noise"]).model_dump())
    truth, t0, rows = VehicleParams(), time.perf_counter(), []

    def hook(r: int, flown: VehicleParams, st: TrainState) -> None:
        rows.append((time.perf_counter() - t0, st.curves[-1]))

    train_rounds(cfg, tc, scenarios, truth, sim_config=sim, on_round=hook)
    wall = rows[-1][0]
    first = next((t for t, row in rows if abs(row["mass_err"]) <= 0.01), None)
    stays = None
    for i in range(len(rows) - 1, -1, -1):
        if abs(rows[i][1]["mass_err"]) > 0.01:
            break
        stays = rows[i - 1][0] if i > 0 else 0.0
    last = rows[-1][1]
    errs = ", ".join(f"{k} {100 * last[k]:+.2f} %" for k in last if k.endswith("_err"))
    n_flights = len(scenarios) * cfg.flights_per_scenario
    print(f"on-policy rounds from {100 * (factor - 1):+.0f} % (bilevel {tc.bilevel_gradient}, "
          f"{cfg.rounds} rounds x {cfg.iterations_per_round} it, {n_flights} flights "
          f"per round): {wall:.1f} s; 1 % mass first after {first and round(first, 1)} s, "
          f"within 1 % from {stays and round(stays, 1)} s on; final {errs}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("train_dir", nargs="?", default="datasets/sim/train")
    ap.add_argument("--bilevel-iters", type=int, default=10)
    ap.add_argument("--bilevel-steps", type=int, default=128)
    ap.add_argument("--no-table", action="store_true", help="skip the ±50 % table")
    ap.add_argument("--no-rounds", action="store_true", help="skip the on-policy rounds")
    ap.add_argument(
        "--stop-at-1pct",
        action="store_true",
        help="stop each throughput run once the mass is within 1 % (same schedule)",
    )
    args = ap.parse_args()
    base = _params()["train"]["trainer"]
    torch.set_num_threads(2)
    print(
        f"{platform.node()} {platform.processor() or platform.machine()} "
        f"{os.cpu_count()} cpus, torch {torch.__version__}, "
        f"{datetime.datetime.now():%Y-%m-%d %H:%M}"
    )
    data = load_steps(Path(args.train_dir))
    print(f"{len(data.names)} flights, {data.n_steps} steps")
    if not args.no_table:
        _table(data, base)
    print("\nthroughput and time to 1 % mass error (all flights, params.yaml train.trainer)")
    for variant, obj, iters, spb in (
        ("mpc_plus", "replay", base["iterations"], base["steps_per_batch"]),
        ("impc", "replay", base["iterations"], base["steps_per_batch"]),
        ("mpc_plus", "bilevel", args.bilevel_iters, args.bilevel_steps),
    ):
        cfg = TrainerConfig(**base | {"variant": variant, "objective": obj,
                                      "iterations": iters, "steps_per_batch": spb})  # fmt: skip
        try:
            last, wall, t1, done = _row(cfg, data, args.stop_at_1pct)
        except Exception as err:  # the offline bilevel run may leave the feasible mass range
            print(f"{variant} {obj}: stopped: {err}")
            continue
        steps = done * (spb or data.n_steps)
        errs = ", ".join(f"{k} {100 * last[k]:+.2f} %" for k in last if k.endswith("_err"))
        print(
            f"{variant} {obj}: {steps / wall:.0f} steps/s, {wall:.1f} s for {done} of {iters} "
            f"its; 1 % mass after {t1 if t1 is None else round(t1, 1)} s; at the end {errs}"
        )
    if not args.no_rounds:
        for factor in (1.5, 0.5):
            _rounds(factor)


def _table(data: StepData, base: dict[str, Any]) -> None:
    print("\nreplay, mpc_plus: relative errors (%) after the configured iterations")
    print("| init | flights | mass | Jxx | Jyy | Jzz | wall s |")
    print("|---|---|---|---|---|---|---|")
    for f in (1.5, 0.5):
        sets = [(f"{a}°", _subset(data, s)) for a, s in SCENARIO_OF_ANGLE.items()]
        for label, d in [*sets, ("all", data)]:
            if d.n_steps == 0:
                continue
            cfg = TrainerConfig(**base | {"initial_mass_factor": f, "initial_inertia_factor": f})
            last, wall, _, _ = _row(cfg, d)
            errs = " | ".join(f"{100 * last[k]:+.2f}" for k in
                              ("mass_err", "Jxx_err", "Jyy_err", "Jzz_err"))  # fmt: skip
            print(f"| {100 * (f - 1):+.0f}% | {label} | {errs} | {wall:.1f} |")


if __name__ == "__main__":
    main()
