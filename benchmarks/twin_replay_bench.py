"""Held-out open-loop rate replay: the twin vs the nominal model vs today's one-step fit.

For every ingested real log with setpoints: the twin (:mod:`impc.reallog.twin`, no
bootstrap) and the one-step effectiveness fit (:mod:`impc.reallog.effectiveness`) are fitted
on the first 80 % of the log; from the measured body rate at the start of each window of
the held-out last 20 % (non-overlapping windows of 0.1 / 0.25 / 0.5 s), the logged setpoints
are replayed open loop through each model and the predicted rate at the window's end is
compared with the gyro. Models: ``hold`` (the rate stays: the floor any model must beat),
``nominal`` (the configured initial guess g_τ = (20, 20, 5), no delay, no lag),
``one_step`` (today's fit: gains and offsets, no delay), ``twin`` (gains, offsets, delay
and lag). Rates only (attitude replay is not done here). Prints one Markdown row per log,
model and horizon: RMSE of the rate vector at the horizon, rad/s.

Usage: ``python benchmarks/twin_replay_bench.py [REAL_DIR]`` (default /tmp/full18/datasets/real)
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

from impc.io.reader import read_flight
from impc.reallog.config import EffectivenessConfig
from impc.reallog.effectiveness import fit_gains, steps_from_log
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.data import fit_data
from impc.reallog.twin.fit import Fit, FitData, fit_twin, predict_rate_change, windows
from impc.reallog.twin.geometry import normalised_allocation, vehicle_geometry
from impc.sim.vehicle_file import IRIS

LOGS = ("px4_real_flight_stabilized", "px4_sitl_mission_groundtruth")
HORIZONS_S = (0.1, 0.25, 0.5)


def _no_lag(gain: np.ndarray, offset: np.ndarray) -> Fit:
    return Fit(0.0, 0.0, 0.0, gain, offset, 0.0, np.zeros(4))


def bench(where: Path) -> list[tuple[str, float, float, int]]:
    """(model, horizon s, RMSE rad/s, windows) on one log."""
    flight = read_flight(where)
    cfg = TwinConfig(bootstrap={"replicates": 0})
    # the allocation only marks motor saturation; the Iris's X stands in for the geometry
    data, used = fit_data(
        flight, cfg, where, normalised_allocation(vehicle_geometry(IRIS.airframe, "iris"))
    )
    split = round(0.8 * len(data.rows))
    train = FitData(data.t_imu_s, data.gyro_rad_s, data.accel_z_m_s2, data.t_ctrl_s, data.u,
                    data.rows[:split])  # fmt: skip
    linear = used["setpoint_rate_hz"] < 0.5 * used["imu_rate_hz"]
    twin, _ = fit_twin(train, cfg, linear)
    g = fit_gains(steps_from_log(flight), EffectivenessConfig())
    ecfg = EffectivenessConfig()
    models = {
        "nominal": (_no_lag(np.array(ecfg.initial_torque_gain_rad_s2), np.zeros(3)), False),
        "one_step": (_no_lag(g.torque, g.torque_offset), False),
        "twin": (twin, linear),
    }
    out = []
    held = data.rows[split:]
    for h in HORIZONS_S:
        ka, kb = windows(held, max(1, round(h * used["imu_rate_hz"])))
        truth = data.gyro_rad_s[kb]
        start = data.gyro_rad_s[ka]
        rmse = float(np.sqrt(((truth - start) ** 2).sum(-1).mean()))
        out.append(("hold", h, rmse, len(ka)))
        for name, (fit, lin) in models.items():
            pred = start + predict_rate_change(data, cfg, fit, lin, ka, kb)
            out.append((name, h, float(np.sqrt(((truth - pred) ** 2).sum(-1).mean())), len(ka)))
    print(f"# {where.name}: twin delay {1e3 * twin.delay_s:.1f} ms, lag {1e3 * twin.tau_s:.1f} ms, "
          f"g_tau {np.round(twin.torque_gain_rad_s2, 3)}; one-step g_tau {np.round(g.torque, 3)}",
          file=sys.stderr)  # fmt: skip
    return out


def main() -> None:
    real = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/tmp/full18/datasets/real")
    print(f"{platform.platform()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print("| log | horizon s | windows | hold | nominal | one-step | twin |")
    print("|---|---|---|---|---|---|---|")
    for name in LOGS:
        rows = bench(real / name)
        for h in HORIZONS_S:
            got = {m: (v, n) for m, hh, v, n in rows if hh == h}
            cells = " | ".join(f"{got[m][0]:.4f}" for m in ("hold", "nominal", "one_step", "twin"))
            print(f"| {name} | {h} | {got['twin'][1]} | {cells} |")


if __name__ == "__main__":
    main()
