"""Held-out open-loop replay (body rates and attitude): twin vs nominal vs one-step fit.

For every ingested real log with setpoints: the twin (:func:`impc.reallog.twin.replay.
fit_for_replay`, as the ``train_twin`` stage fits it, no bootstrap) and the one-step
effectiveness fit (:mod:`impc.reallog.effectiveness`, its own first 80 %) are fitted on the
first 80 % of the used samples; the last 20 % is touched by neither the fit nor the
twin's candidate selection. From the measured body rate at the start of each
non-overlapping window of the held-out part (0.1 / 0.25 / 0.5 s) the logged setpoints are
replayed open loop through each model; the rate at the window's end is compared with the
gyro, and the rate integrated from the logged attitude at the window's start
(:mod:`impc.reallog.twin.attitude`) with the logged attitude at its end. Models: ``hold``
(the rate stays), ``nominal`` (g_τ = (20, 20, 5), no delay, no lag, no offset),
``one_step`` (gains and offsets, no delay), ``twin`` (gains, offsets, delay and lag).
Prints one Markdown row per log and horizon (RMSE of the rate vector, rad/s, and of the
attitude angle, degrees) and writes the figure (predicted vs logged rates, the first
0.25 s windows of the held-out part).

Usage: ``python benchmarks/twin_replay_bench.py [REAL_DIR [PNG]]``
(default /tmp/full20/datasets/real, benchmarks/twin_replay.png)
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from impc.io.reader import read_flight
from impc.reallog.config import EffectivenessConfig
from impc.reallog.effectiveness import fit_gains, steps_from_log
from impc.reallog.twin.attitude import (
    angle_error_deg,
    attitude_at,
    integrate_body_rate,
    logged_attitude,
)
from impc.reallog.twin.config import TwinConfig
from impc.reallog.twin.data import fit_data
from impc.reallog.twin.fit import Fit, windows
from impc.reallog.twin.geometry import normalised_allocation, vehicle_geometry
from impc.reallog.twin.replay import fit_for_replay, replay_rates
from impc.reallog.twin.replay_figure import ReplayPanel, replay_figure
from impc.sim.vehicle_file import IRIS

LOGS = ("px4_real_flight_stabilized", "px4_sitl_mission_groundtruth")
HORIZONS_S = (0.1, 0.25, 0.5)
MODELS = ("hold", "nominal", "one_step", "twin", "twin_selected")
FIGURE_WINDOWS = 12


def _no_lag(gain: np.ndarray, offset: np.ndarray) -> Fit:
    return Fit(0.0, 0.0, 0.0, gain, offset, 0.0, np.zeros(4))


def _paired_interval(se_a: np.ndarray, se_b: np.ndarray, n: int = 2000) -> str:
    """Difference of the two RMSEs and its 95 % percentile interval over windows drawn with
    replacement (seeded)."""
    rng = np.random.default_rng(0)
    i = rng.integers(0, len(se_a), (n, len(se_a)))
    d = np.sqrt(se_a[i].mean(1)) - np.sqrt(se_b[i].mean(1))
    lo, hi = np.percentile(d, [2.5, 97.5])
    return f"{np.sqrt(se_a.mean()) - np.sqrt(se_b.mean()):+.4f} [{lo:+.4f}, {hi:+.4f}]"


def bench(where: Path) -> tuple[dict[tuple[str, float], tuple[float, float, int]], ReplayPanel]:
    """(model, horizon s) -> (rate RMSE rad/s, attitude RMSE deg, windows); the figure panel."""
    flight = read_flight(where)
    cfg = TwinConfig(bootstrap={"replicates": 0})
    # the allocation only marks motor saturation; the Iris's X stands in for the geometry
    data, used = fit_data(
        flight, cfg, where, normalised_allocation(vehicle_geometry(IRIS.airframe, "iris"))
    )
    split = round(0.8 * len(data.rows))
    rate = used["imu_rate_hz"]
    sparse = used["setpoint_rate_hz"] < 0.5 * rate
    fit_part = replace(data, rows=data.rows[:split])
    twin, _, chosen = fit_for_replay(fit_part, cfg, sparse, rate)  # the stage's default
    selected = cfg.model_copy(update={"select_horizon_s": 0.25})
    twin_sel, _, chosen_sel = fit_for_replay(fit_part, selected, sparse, rate)
    ecfg = EffectivenessConfig()
    g = fit_gains(steps_from_log(flight), ecfg)
    zero = _no_lag(np.zeros(3), np.zeros(3))
    models = {
        "hold": (zero, False),
        "nominal": (_no_lag(np.array(ecfg.initial_torque_gain_rad_s2), np.zeros(3)), False),
        "one_step": (_no_lag(g.torque, g.torque_offset), False),
        "twin": (twin, bool(chosen["linear"])),
        "twin_selected": (twin_sel, bool(chosen_sel["linear"])),
    }
    att = logged_attitude(flight)
    assert att is not None, where
    t_att, q_att, att_name = att
    held = data.rows[split:]
    out = {}
    panel = ReplayPanel(f"{where.name} (held out; attitude: {att_name})", np.empty(0), np.empty(0))
    for h in HORIZONS_S:
        s = max(1, round(h * rate))
        ka, kb = windows(held, s)
        inside = (data.t_imu_s[ka] >= t_att[0]) & (data.t_imu_s[kb] <= t_att[-1])
        ka, kb = ka[inside], kb[inside]
        tw = data.t_imu_s[ka[:, None] + np.arange(s + 1)]
        q0, q1 = attitude_at(t_att, q_att, tw[:, 0]), attitude_at(t_att, q_att, tw[:, -1])
        per_window: dict[str, np.ndarray] = {}
        for name, (fit, lin) in models.items():
            w = replay_rates(data, cfg, fit, lin, ka, s)
            se = ((data.gyro_rad_s[kb] - w[:, -1]) ** 2).sum(-1)
            e_att = np.sqrt((angle_error_deg(integrate_body_rate(q0, w, tw), q1) ** 2).mean())
            out[(name, h)] = (float(np.sqrt(se.mean())), float(e_att), len(ka))
            per_window[name] = se
            if h == 0.25 and name not in ("hold", "twin_selected"):
                panel.replayed[name] = (tw[:FIGURE_WINDOWS], w[:FIGURE_WINDOWS])
        if h == 0.25:
            print(f"# {where.name} 0.25 s: twin - one_step rate RMSE "
                  f"{_paired_interval(per_window['twin'], per_window['one_step'])} rad/s; "
                  "selected - one_step "
                  f"{_paired_interval(per_window['twin_selected'], per_window['one_step'])} rad/s "
                  "(95 % over resampled windows)", file=sys.stderr)  # fmt: skip
            span = slice(ka[0], kb[min(FIGURE_WINDOWS, len(kb)) - 1] + 1)
            panel = replace(panel, t_s=data.t_imu_s[span], gyro_rad_s=data.gyro_rad_s[span])
    print(f"# {where.name}: twin {'interpolated' if chosen['linear'] else 'held'} setpoints, "
          f"{chosen['window_imu_intervals']} IMU intervals per window, delay "
          f"{1e3 * twin.delay_s:.1f} ms, lag {1e3 * twin.tau_s:.1f} ms, g_tau "
          f"{np.round(twin.torque_gain_rad_s2, 3)}, c {np.round(twin.torque_offset_rad_s2, 3)}; "
          f"one-step g_tau {np.round(g.torque, 3)}, c {np.round(g.torque_offset, 3)}",
          file=sys.stderr)  # fmt: skip
    return out, panel


def main() -> None:
    real = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/tmp/full20/datasets/real")
    png = Path(sys.argv[2]) if len(sys.argv) > 2 else Path("benchmarks/twin_replay.png")
    print(f"{platform.platform()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    head = " | ".join(f"{m} rate" for m in MODELS) + " | " + " | ".join(f"{m} att°" for m in MODELS)
    print(f"| log | horizon s | windows | {head} |")
    print("|---|---|---|" + "---|" * 2 * len(MODELS))
    panels = []
    for name in LOGS:
        got, panel = bench(real / name)
        panels.append(panel)
        for h in HORIZONS_S:
            rates = " | ".join(f"{got[(m, h)][0]:.4f}" for m in MODELS)
            atts = " | ".join(f"{got[(m, h)][1]:.3f}" for m in MODELS)
            print(f"| {name} | {h} | {got[('twin', h)][2]} | {rates} | {atts} |")
    replay_figure(panels, png)


if __name__ == "__main__":
    main()
