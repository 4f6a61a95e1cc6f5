"""Training benchmark: Table-3-like recovery (replay), throughput per objective, time to 1 %.

Usage: ``python benchmarks/train_bench.py [SIM_TRAIN_DIR] [--bilevel-iters N]``.
Prints the machine and date first. Uses 2 threads.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from pathlib import Path

import torch

from impc.learn.dataset import StepData, load_steps
from impc.learn.trainer import TrainerConfig, train

SCENARIO_OF_ANGLE = {0: "hover", 10: "tilt_10", 15: "tilt_15", 20: "tilt_20"}


def _subset(data: StepData, scenario: str) -> StepData:
    keep = [i for i, n in enumerate(data.names) if f"_{scenario}_" in f"_{n}_"]
    mask = torch.isin(data.flight, torch.tensor(keep))
    return data.subset(torch.nonzero(mask).squeeze(-1))


def _row(cfg: TrainerConfig, data: StepData) -> tuple[dict[str, float], float, float | None]:
    t0 = time.perf_counter()
    reached: list[float] = []

    def tick(done: int, total: int, row: dict[str, float]) -> None:
        if not reached and abs(row.get("mass_err", 1.0)) <= 0.01:
            reached.append(time.perf_counter() - t0)

    state = train(data, cfg, progress=tick)
    return state.curves[-1], time.perf_counter() - t0, reached[0] if reached else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("train_dir", nargs="?", default="datasets/sim/train")
    ap.add_argument("--bilevel-iters", type=int, default=10)
    ap.add_argument("--bilevel-steps", type=int, default=128)
    args = ap.parse_args()
    torch.set_num_threads(2)
    print(
        f"{platform.node()} {platform.processor() or platform.machine()} "
        f"{os.cpu_count()} cpus, torch {torch.__version__}, "
        f"{datetime.datetime.now():%Y-%m-%d %H:%M}"
    )
    data = load_steps(Path(args.train_dir))
    print(f"{len(data.names)} flights, {data.n_steps} steps")
    print("\nreplay, mpc_plus: relative errors (%) after 400 iterations")
    print("| init | flights | mass | Jxx | Jyy | Jzz | wall s |")
    print("|---|---|---|---|---|---|---|")
    for f in (1.5, 0.5):
        sets = [(f"{a}°", _subset(data, s)) for a, s in SCENARIO_OF_ANGLE.items()]
        for label, d in [*sets, ("all", data)]:
            if d.n_steps == 0:
                continue
            cfg = TrainerConfig(initial_mass_factor=f, initial_inertia_factor=f)
            last, wall, _ = _row(cfg, d)
            errs = " | ".join(f"{100 * last[k]:+.2f}" for k in
                              ("mass_err", "Jxx_err", "Jyy_err", "Jzz_err"))  # fmt: skip
            print(f"| {100 * (f - 1):+.0f}% | {label} | {errs} | {wall:.1f} |")
    print("\nthroughput and time to 1 % mass error (all flights)")
    for obj, iters, spb in (
        ("replay", 400, 0),
        ("bilevel", args.bilevel_iters, args.bilevel_steps),
    ):
        cfg = TrainerConfig(objective=obj, iterations=iters, steps_per_batch=spb)  # type: ignore[arg-type]
        try:
            last, wall, t1 = _row(cfg, data)
        except Exception as err:  # the bilevel run may leave the feasible mass range
            print(f"{obj}: stopped: {err}")
            continue
        steps = iters * (spb or data.n_steps)
        print(
            f"{obj}: {steps / wall:.0f} steps/s, {wall:.1f} s for {iters} its; "
            f"1 % mass after {t1 if t1 is None else round(t1, 1)} s; final {last}"
        )


if __name__ == "__main__":
    main()
