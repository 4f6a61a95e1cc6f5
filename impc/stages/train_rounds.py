"""Stage ``train_rounds``: on-policy rounds of fly-then-train (:mod:`impc.imperative.rounds`).

Reads section ``train_rounds`` (:class:`TrainRoundsConfig`), ``generate.noise`` (the rounds
fly with the simulator settings the logged data had) and ``paths``; writes atomically
``<models_dir>/rounds_<variant>/``: what :mod:`impc.stages.train` writes for a variant
(weights, ``learned_params.json``, ``config.json``, ``curves.csv``/``.png``, written by
:mod:`impc.imperative.outputs`) plus
``rounds.csv``, one row per round: the mass and principal inertia flown and their errors.
A partial run resumes from ``<models_dir>/.checkpoints/rounds_<variant>.pt`` (written after
every round, the rounds table inside the same file; one of another config is discarded).
Same config → same bytes.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path

from safetensors.torch import save_file

from impc.config import load_section
from impc.dynamics.vehicle import VehicleParams
from impc.imperative.checkpoint import StaleCheckpointError, load_checkpoint, save_checkpoint
from impc.imperative.outputs import summary, tensors, write_curves
from impc.imperative.rounds import (
    believed_vehicle,
    fly_steps,
    round_flights,
    rounds_trainer,
    train_rounds,
)
from impc.imperative.trainer import TrainState, make_state
from impc.io.atomic import atomic_dir
from impc.scale.executor import open_executor
from impc.sim.config import NoiseConfig, SimConfig
from impc.sim.scenario import load_scenarios
from impc.sim.vehicle_file import load_vehicle
from impc.stages.sections import Paths, TrainRoundsConfig, load_stage

SECTION = "train_rounds"


def load_config(
    params: Path, overrides: list[str] | None = None
) -> tuple[TrainRoundsConfig, NoiseConfig, Paths]:
    """Section ``train_rounds`` (with overrides), ``generate.noise`` and :class:`Paths` (the
    vehicle file checked)."""
    cfg, paths = load_stage(TrainRoundsConfig, params, SECTION, overrides)
    load_vehicle(paths.vehicle_file)
    return cfg, load_section(NoiseConfig, params, "generate.noise"), paths


def _vehicle_row(r: int, flown: VehicleParams, truth: VehicleParams) -> dict[str, float]:
    row = {"round": float(r), "mass_kg": flown.mass_kg,
           "mass_err": flown.mass_kg / truth.mass_kg - 1.0}  # fmt: skip
    for i, a in enumerate("xyz"):
        row[f"J{a}{a}_kgm2"] = flown.inertia_kgm2[i][i]
        row[f"J{a}{a}_err"] = flown.inertia_kgm2[i][i] / truth.inertia_kgm2[i][i] - 1.0
    return row


def _csv(rows: list[dict[str, float]]) -> str:
    keys = list(rows[0])
    body = [",".join(f"{r[k]:.10g}" for k in keys) for r in rows]
    return "\n".join([",".join(keys), *body]) + "\n"


def run(
    cfg: TrainRoundsConfig,
    noise: NoiseConfig,
    paths: Paths,
    progress: Callable[[int, int, dict[str, float]], None] | None = None,
) -> Path:
    """Run every round and write the outputs; return the output folder."""
    tc = rounds_trainer(cfg.rounds, cfg.trainer)
    scenarios = load_scenarios(paths.scenarios_dir, cfg.rounds.scenarios)
    vehicle = load_vehicle(paths.vehicle_file)
    truth = vehicle.airframe
    sim_cfg = SimConfig(**noise.model_dump(), imu=vehicle.imu)
    name = f"rounds_{tc.variant}"
    ckpt = paths.models_dir / ".checkpoints" / f"{name}.pt"
    key = hashlib.sha256(json.dumps([cfg.model_dump(mode="json"), noise.model_dump(mode="json"),
                                     [s.model_dump(mode="json") for s in scenarios],
                                     vehicle.model_dump(mode="json")],
                                    sort_keys=True).encode()).hexdigest()  # fmt: skip
    state, rows, start = make_state(tc, truth), [], 0
    ckpt.with_suffix(".json").unlink(missing_ok=True)  # the older layout's separate table
    if ckpt.is_file():
        try:
            rows = list(load_checkpoint(state, ckpt, key=key))
            start = len(rows)
        except StaleCheckpointError:  # another config's: start afresh
            state = make_state(tc, truth)
            ckpt.unlink()

    def after_round(r: int, flown: VehicleParams, st: TrainState) -> None:
        rows.append(_vehicle_row(r, flown, truth))
        save_checkpoint(st, ckpt, key=key, extra=rows)  # table and state: one atomic file
        if progress is not None:
            progress(r + 1, cfg.rounds.rounds, st.curves[-1])

    with open_executor(paths.executor) as ex:
        state = train_rounds(cfg.rounds, cfg.trainer, scenarios, truth, sim_config=sim_cfg,
                             state=state, start_round=start, on_round=after_round,
                             executor=ex)  # fmt: skip
        # the summary's attitude RMSE: on the flights the final belief flies (one more round)
        final = round_flights(cfg.rounds, scenarios, cfg.rounds.rounds)
        data = fly_steps(final, believed_vehicle(state, truth), truth, sim_cfg, executor=ex)
    with atomic_dir(paths.models_dir / name) as out:
        save_file(tensors(state), str(out / "weights.safetensors"))
        info = summary(tc, state, data) | {"rounds": cfg.rounds.rounds}
        (out / "learned_params.json").write_text(
            json.dumps(info, indent=2, sort_keys=True) + "\n", encoding="utf-8")  # fmt: skip
        snap = json.dumps(cfg.model_dump(mode="json"), indent=2, sort_keys=True) + "\n"
        (out / "config.json").write_text(snap, encoding="utf-8")
        (out / "rounds.csv").write_text(_csv(rows), encoding="utf-8")
        write_curves(state, out, f"{name} ({tc.objective}, {tc.bilevel_gradient})")
    ckpt.unlink(missing_ok=True)
    if ckpt.parent.is_dir() and not any(ckpt.parent.iterdir()):
        shutil.rmtree(ckpt.parent)
    return paths.models_dir / name


__all__ = ["SECTION", "TrainRoundsConfig", "load_config", "run"]
