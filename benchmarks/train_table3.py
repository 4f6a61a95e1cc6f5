"""Table-3-like benchmark: learned mass and principal inertia by initial attitude (paper §4).

Usage: ``python benchmarks/train_table3.py [SIM_TRAIN_DIR] [--iterations N]
[--variants mpc_plus impc] [--factors 1.5 0.5]``.

For each initial guess (nominal × factor), each training subset (the flights of one
initial attitude: 0° = ``hover``, 10°/15°/20° = ``tilt_10/15/20``) and each variant, trains
from scratch (replay objective, the ``train`` section of ``pipeline/params.yaml`` unless
``--params`` says otherwise) and prints the final relative errors (%) beside the paper's
iMPC figures (:data:`impc.report.paper.TABLE3_LEARNED`, 50 % initial error).

Hover flights do not excite the rotational dynamics (the torques only reject noise), so the
inertia is *not identifiable* from them: those cells are printed as ``n.i. (x.xx)`` with
the value the optimiser happened to end at, never as a result. Prints the machine and date
first; 1 thread.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from pathlib import Path

import torch
import yaml

from impc.io.reader import find_flights, read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_IMU
from impc.learn.dataset import build_steps
from impc.learn.trainer import TrainerConfig, train
from impc.report.paper import TABLE3_LEARNED

SCENARIO_OF_ANGLE = {0: "hover", 10: "tilt_10", 15: "tilt_15", 20: "tilt_20"}
NOT_IDENTIFIABLE_J = {0}  # initial attitudes whose flights cannot excite the inertia


def _base_config(params: Path) -> dict[str, object]:
    if not params.is_file():
        return {}
    doc = yaml.safe_load(params.read_text(encoding="utf-8")) or {}
    trainer = (doc.get("train") or {}).get("trainer") or {}
    return dict(trainer)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("train_dir", nargs="?", default="datasets/sim/train")
    ap.add_argument("--params", type=Path, default=Path("pipeline/params.yaml"))
    ap.add_argument("--iterations", type=int, default=400)
    ap.add_argument("--variants", nargs="+", default=["mpc_plus", "impc"])
    ap.add_argument("--factors", nargs="+", type=float, default=[1.5, 0.5])
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(
        f"{platform.node()} {platform.processor() or platform.machine()} "
        f"{os.cpu_count()} cpus, torch {torch.__version__}, "
        f"{datetime.datetime.now():%Y-%m-%d %H:%M}"
    )
    paths = find_flights(Path(args.train_dir))
    logs = {p.name: read_flight(p, require=(TOPIC_IMU, TOPIC_CONTROL)) for p in paths}
    base = _base_config(args.params)
    print(f"{len(logs)} flights under {args.train_dir}; {args.iterations} iterations, replay")
    print("\nfinal relative errors (%), paper = iMPC from 50 % (MOI = its inertia figure)")
    print("| variant | init | angle | flights | mass | Jxx | Jyy | Jzz | paper mass | paper MOI "
          "| wall s |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for variant in args.variants:
        for f in args.factors:
            for angle, scenario in SCENARIO_OF_ANGLE.items():
                names = [n for n in logs if f"_{scenario}_" in f"_{n}_"]
                if not names:
                    continue
                data = build_steps([logs[n] for n in names], names)
                cfg = TrainerConfig.model_validate(
                    base
                    | {
                        "variant": variant,
                        "objective": "replay",
                        "iterations": args.iterations,
                        "initial_mass_factor": f,
                        "initial_inertia_factor": f,
                    }
                )
                t0 = time.perf_counter()
                last = train(data, cfg).curves[-1]
                wall = time.perf_counter() - t0
                cells = [f"{100 * abs(last['mass_err']):.2f}"]
                for a in "xyz":
                    v = f"{100 * abs(last[f'J{a}{a}_err']):.2f}"
                    cells.append(f"n.i. ({v})" if angle in NOT_IDENTIFIABLE_J else v)
                moi, mass = TABLE3_LEARNED[angle]
                print(
                    f"| {variant} | {100 * (f - 1):+.0f}% | {angle}° | {len(names)} | "
                    f"{' | '.join(cells)} | {mass:.2f} | {moi:.2f} | {wall:.1f} |"
                )
    print(
        "\nn.i.: not identifiable. Hover flights carry no torque excitation beyond noise "
        "rejection: J is only weakly constrained and biased by them (measured: +50 % and "
        "-50 % end at the same wrong point, 18-32 % off). The paper reports 0.96 % there."
    )


if __name__ == "__main__":
    main()
