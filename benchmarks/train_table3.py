"""Table-3-like benchmark: learned mass and principal inertia by initial attitude (paper §4).

Usage: ``python benchmarks/train_table3.py [SIM_TRAIN_DIR] [--iterations N]
[--variants mpc_plus impc] [--factors 1.5 0.5] [--angles 0 10 15 20]
[--objective replay|bilevel]``.

For each initial guess (nominal × factor), each initial attitude (0° = ``hover``,
10°/15°/20° = ``tilt_10/15/20``) and each variant, trains from scratch and prints the final
relative errors (%) beside the paper's iMPC figures (:data:`impc.report.paper.TABLE3_LEARNED`,
50 % initial error):

* ``replay`` (default): offline on the flights of that attitude in ``SIM_TRAIN_DIR`` (the
  ``train`` section of ``pipeline/params.yaml``);
* ``bilevel``: the on-policy rounds of ``train_rounds`` (first-order bi-level gradient)
  flying only that attitude's scenario, ``flights_per_scenario`` × 4 flights per round
  (the stage flies 4 per round, one per attitude); ``--variants`` is ignored (mpc_plus).

Prints the machine and date first; 1 thread.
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

import torch
import yaml

from impc.dynamics.vehicle import VehicleParams
from impc.imperative.dataset import build_steps
from impc.imperative.rounds import RoundsConfig, train_rounds
from impc.imperative.trainer import TrainerConfig, train
from impc.io.reader import find_flights, read_flight
from impc.io.schema import TOPIC_CONTROL, TOPIC_IMU
from impc.report.paper import TABLE3_LEARNED
from impc.sim.config import NoiseConfig, SimConfig
from impc.sim.scenario import load_scenarios

SCENARIO_OF_ANGLE = {0: "hover", 10: "tilt_10", 15: "tilt_15", 20: "tilt_20"}


def _base_config(params: Path) -> dict[str, object]:
    if not params.is_file():
        return {}
    doc = yaml.safe_load(params.read_text(encoding="utf-8")) or {}
    trainer = (doc.get("train") or {}).get("trainer") or {}
    return dict(trainer)


def _bilevel_row(params: Path, scenario: str, factor: float) -> dict[str, float]:
    """Final curve row of the on-policy rounds flying only ``scenario``."""
    doc = yaml.safe_load(params.read_text(encoding="utf-8"))
    sec = doc["train_rounds"]
    rounds = RoundsConfig(
        **sec["rounds"]
        | {
            "scenarios": [scenario],
            "flights_per_scenario": 4 * sec["rounds"]["flights_per_scenario"],
        }
    )
    init = {"initial_mass_factor": factor, "initial_inertia_factor": factor}
    tc = TrainerConfig(**sec["trainer"] | init)
    scenarios = load_scenarios(Path(doc["paths"]["scenarios_dir"]), [scenario])
    sim = SimConfig(**NoiseConfig(**doc["generate"]["noise"]).model_dump())
    state = train_rounds(rounds, tc, scenarios, VehicleParams(), sim_config=sim)
    return state.curves[-1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("train_dir", nargs="?", default="datasets/sim/train")
    ap.add_argument("--params", type=Path, default=Path("pipeline/params.yaml"))
    ap.add_argument("--iterations", type=int, default=400)
    ap.add_argument("--variants", nargs="+", default=["mpc_plus", "impc"])
    ap.add_argument("--factors", nargs="+", type=float, default=[1.5, 0.5])
    ap.add_argument("--angles", nargs="+", type=int, default=list(SCENARIO_OF_ANGLE))
    ap.add_argument("--objective", choices=["replay", "bilevel"], default="replay")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(
        f"{platform.node()} {platform.processor() or platform.machine()} "
        f"{os.cpu_count()} cpus, torch {torch.__version__}, "
        f"{datetime.datetime.now():%Y-%m-%d %H:%M}"
    )
    logs = {}
    if args.objective == "replay":
        paths = find_flights(Path(args.train_dir))
        logs = {p.name: read_flight(p, require=(TOPIC_IMU, TOPIC_CONTROL)) for p in paths}
        print(f"{len(logs)} flights under {args.train_dir}; {args.iterations} iterations, replay")
    else:
        print("on-policy rounds (train_rounds of the params), one attitude per run")
    base = _base_config(args.params)
    print("\nfinal relative errors (%), paper = iMPC from 50 % (MOI = its inertia figure)")
    print("| variant | objective | init | angle | flights | mass | Jxx | Jyy | Jzz "
          "| paper mass | paper MOI | wall s |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    variants = args.variants if args.objective == "replay" else ["mpc_plus"]
    for variant in variants:
        for f in args.factors:
            for angle in args.angles:
                scenario = SCENARIO_OF_ANGLE[angle]
                t0 = time.perf_counter()
                if args.objective == "bilevel":
                    last, n_flights = _bilevel_row(args.params, scenario, f), "rounds"
                else:
                    names = [n for n in logs if f"_{scenario}_" in f"_{n}_"]
                    if not names:
                        continue
                    data = build_steps([logs[n] for n in names], names)
                    cfg = TrainerConfig.model_validate(base | {
                        "variant": variant, "objective": "replay",
                        "iterations": args.iterations,
                        "initial_mass_factor": f, "initial_inertia_factor": f,
                    })  # fmt: skip
                    last, n_flights = train(data, cfg).curves[-1], str(len(names))
                wall = time.perf_counter() - t0
                cells = [f"{100 * last[k]:+.2f}" for k in ("mass_err", "Jxx_err", "Jyy_err",
                                                             "Jzz_err")]  # fmt: skip
                moi, mass = TABLE3_LEARNED[angle]
                print(
                    f"| {variant} | {args.objective} | {100 * (f - 1):+.0f}% | {angle}° | "
                    f"{n_flights} | {' | '.join(cells)} | {mass:.2f} | {moi:.2f} | {wall:.1f} |",
                    flush=True,
                )


if __name__ == "__main__":
    main()
