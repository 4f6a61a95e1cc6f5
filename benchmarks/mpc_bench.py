"""Benchmark: impc MPC vs PyPose pp.module.MPC (and locuslab mpc.pytorch if installed).

Same problem: 12-state quadrotor, N = 20, dt = 0.02 s, RK4, 20° start on all Euler angles.
Ours: forward cold, forward warm (median over a 100-step closed loop), backward (implicit
gradient of ‖x₁‖² w.r.t. mass and inertia), at B = 1, 32, 512. Run: python benchmarks/mpc_bench.py
"""

from __future__ import annotations

import datetime
import math
import platform
import statistics
import time

import torch

from impc.control import MPC, MPCConfig
from impc.control.cost import CostWeights
from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.vehicle import VehicleParams

F64 = torch.float64
N, DT = 20, 0.02


def _start(B: int) -> torch.Tensor:
    x = torch.zeros(B, 12, dtype=F64)
    x[:, 3:6] = math.radians(20.0)
    return x


def bench_ours(B: int, steps: int = 100) -> dict[str, float]:
    veh = VehicleParams()
    m = torch.tensor(veh.mass_kg, dtype=F64)
    J = torch.tensor(veh.inertia_kgm2, dtype=F64)
    mpc = MPC(veh, MPCConfig())
    x = _start(B)
    t = time.perf_counter()
    with torch.no_grad():
        sol = mpc(x, m, J)
    cold = time.perf_counter() - t
    warm = []
    for _ in range(steps):
        x = rk4_step(x, sol.first_action, m, J, DT)
        t = time.perf_counter()
        with torch.no_grad():
            sol = mpc(x, m, J)
        warm.append(time.perf_counter() - t)
    mg = m.clone().requires_grad_(True)
    Jg = J.clone().requires_grad_(True)
    mpc.reset()
    s = mpc(_start(B), mg, Jg)
    loss = s.x[:, 1].square().sum()
    t = time.perf_counter()
    loss.backward()
    bwd = time.perf_counter() - t
    return {"cold": cold * 1e3, "warm": statistics.median(warm) * 1e3, "bwd": bwd * 1e3}


def bench_pypose(reps: int = 2) -> dict[str, float]:
    import pypose as pp

    veh = VehicleParams()
    m = torch.tensor(veh.mass_kg, dtype=F64)
    J = torch.tensor(veh.inertia_kgm2, dtype=F64)

    class Quad(pp.module.NLS):  # type: ignore[misc]
        def state_transition(self, state, input, t=None):  # type: ignore[no-untyped-def]
            return rk4_step(state.clone(), input, m, J, DT)

        def observation(self, state, input, t=None):  # type: ignore[no-untyped-def]
            return state

    Q = CostWeights(terminal_factor=0.0).stage_matrix(F64)
    mu_ref = torch.zeros(16, dtype=F64)
    mu_ref[12] = veh.hover_thrust_n
    sysm = Quad()
    sysm.jacargs = {"vectorize": True, "strategy": "reverse-mode", "create_graph": True}
    times, bwd = [], []
    for _ in range(reps):
        solver = pp.module.MPC(
            sysm, (2 * Q).expand(1, N, 16, 16), (-2 * Q @ mu_ref).expand(1, N, 16), N,
            stepper=pp.utils.ReduceToBason(steps=10),
        )  # fmt: skip
        x0 = _start(1).requires_grad_(True)
        t = time.perf_counter()
        x, _u, _ = solver(DT, x0, u_init=mu_ref[12:].expand(1, N, 4).clone())
        times.append(time.perf_counter() - t)
        t = time.perf_counter()
        x[:, 1].square().sum().backward()
        bwd.append(time.perf_counter() - t)
    return {"cold": statistics.median(times) * 1e3, "bwd": statistics.median(bwd) * 1e3}


def main() -> None:
    torch.set_num_threads(1)
    print(f"# impc MPC benchmark, {datetime.datetime.now().isoformat(timespec='seconds')}")
    print(f"# {platform.node()} {platform.processor() or platform.machine()}, torch {torch.__version__},"  # noqa: E501
          f" threads {torch.get_num_threads()}, float64")  # fmt: skip
    rows = {B: bench_ours(B, 100 if B < 512 else 30) for B in (1, 32, 512)}
    print("| solver | B | fwd cold ms | fwd warm ms | warm ms/problem | bwd ms |")
    print("|---|---|---|---|---|---|")
    for B, r in rows.items():
        print(
            f"| impc | {B} | {r['cold']:.1f} | {r['warm']:.1f} | {r['warm'] / B:.3f} | {r['bwd']:.1f} |"  # noqa: E501
        )
    try:
        pp_r = bench_pypose()
        print(f"| pypose | 1 | {pp_r['cold']:.1f} | (no warm start) | - | {pp_r['bwd']:.1f} |")
        print(f"ratio pypose/impc at B=1: cold {pp_r['cold'] / rows[1]['cold']:.0f}x, "
              f"vs warm {pp_r['cold'] / rows[1]['warm']:.0f}x, bwd {pp_r['bwd'] / rows[1]['bwd']:.0f}x")  # fmt: skip  # noqa: E501
    except ImportError as exc:
        print(f"pypose unavailable: {exc}")
    try:
        import mpc  # noqa: F401

        print("mpc.pytorch installed but not benchmarked")
    except ImportError:
        print("locuslab mpc.pytorch: not installed (skipped)")


if __name__ == "__main__":
    main()
