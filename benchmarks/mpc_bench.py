"""Benchmark: impc MPC (numba and torch backends) vs PyPose and locuslab mpc.pytorch.

Same problem everywhere: 12-state quadrotor, N = 20, dt = 0.02 s, RK4, rotor-thrust box,
default weights, 20° start on all Euler angles, float64, one torch thread (the numba solve
uses numba's threads, one per core by default, for B >= ``PARALLEL_MIN_BATCH``).

* impc: forward cold (no warm start, median of 5), forward warm (median over a closed loop
  of ``--steps`` steps, warm-started from the shifted previous solution; B = 512 uses
  ``--steps-512``), backward (IMPLICIT gradient of ‖x₁‖² w.r.t. mass and inertia after a cold
  solve, median of 20; 5 at B = 512; after one untimed backward, which loads the adjoint's
  kernels: ~25 ms) at B = 1, 32, 512, for ``backend="auto"`` (numba solve and numba adjoint) and
  ``"torch"``; the ratio backward / warm forward of the same batch (issue 18's bar: <= 2).
* PyPose ``pp.module.MPC`` (0.9.5): B = 1, unconstrained (it has no box constraints), no
  terminal cost, 10 iLQR steps (its ``ReduceToBason``), autograd Jacobians: a few reps.
* locuslab mpc.pytorch: same constrained problem (horizon N+1 states, the terminal weight
  on the last stage), our analytic RK4 Jacobians through its ``GradMethods.ANALYTIC``,
  ``eps = 1e-4`` on the control step: B = 1 and 32, cold only.

Run: ``python benchmarks/mpc_bench.py`` (``--quick`` for a smoke run).
"""

from __future__ import annotations

# first: `import impc` sets the code-path pins (impc/runtime.py) before numpy, torch and
# numba load, so the benchmark runs the code the pipeline runs
import impc  # noqa: F401  isort: skip
import argparse
import datetime
import math
import os
import platform
import statistics
import time
import warnings
from collections.abc import Callable
from typing import Any

import numba
import torch
from torch import Tensor, nn

from impc.control import MPC, MPCConfig
from impc.control.cost import CostWeights
from impc.control.ilqr.numba_backend import PARALLEL_MIN_BATCH
from impc.control.model import make_rigid_body, step, step_jacobians
from impc.dynamics.mixer import mixer_matrix
from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.vehicle import VehicleParams

F64 = torch.float64
N, DT = 20, 0.02
VEH = VehicleParams()


def _start(B: int) -> Tensor:
    x = torch.zeros(B, 12, dtype=F64)
    x[:, 3:6] = math.radians(20.0)
    return x


def _truth() -> tuple[Tensor, Tensor]:
    return torch.tensor(VEH.mass_kg, dtype=F64), torch.tensor(VEH.inertia_kgm2, dtype=F64)


def _timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    t = time.perf_counter()
    out = fn()
    return (time.perf_counter() - t) * 1e3, out


def bench_ours(
    B: int, backend: str, steps: int, reps: int = 5, bwd_reps: int = 5
) -> dict[str, float]:
    """Cold, warm (closed loop) and backward ms of our MPC at batch B (medians of ``reps``
    cold solves and ``bwd_reps`` backwards, after an untimed one)."""
    m, J = _truth()
    mpc = MPC(VEH, MPCConfig(backend=backend))  # type: ignore[arg-type]
    with torch.no_grad():
        mpc(_start(B) * 0.5, m, J)  # load the numba cache / warm torch up, untimed
    cold = []
    for _ in range(reps):
        mpc.reset()
        with torch.no_grad():
            ms, sol = _timed(lambda: mpc(_start(B), m, J))
        cold.append(ms)
    x, warm, its = _start(B), [], []
    for _ in range(steps):
        x = rk4_step(x, sol.first_action, m, J, DT)
        with torch.no_grad():
            ms, sol = _timed(lambda: mpc(x, m, J))  # noqa: B023
        warm.append(ms)
        its.append(sol.iterations)
    bwd = []
    for i in range(bwd_reps + 1):  # the first loads the adjoint's kernels: untimed
        mpc.reset()
        mg, Jg = m.clone().requires_grad_(True), J.clone().requires_grad_(True)
        loss = mpc(_start(B), mg, Jg).x[:, 1].square().sum()
        ms = _timed(loss.backward)[0]
        if i:
            bwd.append(ms)
    return {
        "cold": statistics.median(cold),
        "warm": statistics.median(warm),
        "bwd": statistics.median(bwd),
        "its": statistics.median(its),
    }


def bench_pypose(reps: int) -> dict[str, float]:
    """PyPose ``pp.module.MPC`` at B = 1 (cold solve and backward, median of ``reps``)."""
    import pypose as pp

    m, J = _truth()

    class Quad(pp.module.NLS):  # type: ignore[misc]
        def state_transition(self, state, input, t=None):  # type: ignore[no-untyped-def]
            return rk4_step(state.clone(), input, m, J, DT)

        def observation(self, state, input, t=None):  # type: ignore[no-untyped-def]
            return state

    Q = CostWeights(terminal_factor=0.0).stage_matrix(F64)
    mu_ref = torch.zeros(16, dtype=F64)
    mu_ref[12] = VEH.hover_thrust_n
    sysm = Quad()
    sysm.jacargs = {"vectorize": True, "strategy": "reverse-mode", "create_graph": True}
    fwd, bwd = [], []
    for _ in range(reps):
        solver = pp.module.MPC(
            sysm, (2 * Q).expand(1, N, 16, 16), (-2 * Q @ mu_ref).expand(1, N, 16), N,
            stepper=pp.utils.ReduceToBason(steps=10),
        )  # fmt: skip
        x0 = _start(1).requires_grad_(True)
        u0 = mu_ref[12:].expand(1, N, 4).clone()
        ms, (x, _u, _) = _timed(lambda: solver(DT, x0, u_init=u0))  # noqa: B023
        fwd.append(ms)
        bwd.append(_timed(x[:, 1].square().sum().backward)[0])
    return {"cold": statistics.median(fwd), "bwd": statistics.median(bwd)}


class _RotorQuad(nn.Module):
    """mpc.pytorch dynamics: x⁺ = RK4(x, M v) with analytic Jacobians (``grad_input``)."""

    def __init__(self, mass: Tensor, inertia: Tensor, B: int) -> None:
        super().__init__()
        self.mass, self.inertia, self.B = mass, inertia, B
        self.mix = mixer_matrix(VEH, F64)

    def _body(self, n: int) -> Any:
        return make_rigid_body(self.mass.expand(n), self.inertia.expand(n, 3, 3), DT)

    def forward(self, x: Tensor, v: Tensor) -> Tensor:
        return step(x, v @ self.mix.mT, self._body(x.shape[0]))

    def grad_input(self, x: Tensor, v: Tensor) -> tuple[Tensor, Tensor]:
        _, Fx, Fu = step_jacobians(x, v @ self.mix.mT, self._body(x.shape[0]))
        return Fx, Fu @ self.mix


def bench_locuslab(B: int, reps: int) -> dict[str, float]:
    """locuslab mpc.pytorch on our constrained problem (cold solve, backward, |Δu₀|)."""
    from mpc import mpc as lmpc  # type: ignore[import-untyped]

    m, J = _truth()
    w = CostWeights()
    M = mixer_matrix(VEH, F64)
    Tm = torch.eye(16, dtype=F64)
    Tm[12:, 12:] = M
    C = 2.0 * Tm.mT @ w.stage_matrix(F64) @ Tm  # ½ ΔνᵀCΔν, ν = [x; rotor thrusts]
    C_last = C.clone()
    C_last[:12, :12] = 2.0 * w.terminal_matrix(F64)
    v_ref = torch.full((4,), VEH.hover_thrust_n / 4, dtype=F64)
    nu_ref = torch.cat((torch.zeros(12, dtype=F64), v_ref))
    Cs = torch.stack([C] * N + [C_last]).unsqueeze(1).expand(N + 1, B, 16, 16)
    cs = -(Cs @ nu_ref)
    lo = torch.full((N + 1, B, 4), VEH.rotor_thrust_min_n, dtype=F64)
    hi = torch.full((N + 1, B, 4), VEH.rotor_thrust_max_n, dtype=F64)
    ours = MPC(VEH, MPCConfig(warm_start=False))
    with torch.no_grad():
        u_ours = ours(_start(B), m, J).rotor_thrust_n[:, 0]
    fwd, bwd, err = [], [], 0.0
    for _ in range(reps):
        mg, Jg = m.clone().requires_grad_(True), J.clone().requires_grad_(True)
        solver = lmpc.MPC(
            12, 4, N + 1, u_lower=lo, u_upper=hi, u_init=v_ref.expand(N + 1, B, 4).clone(),
            lqr_iter=50, grad_method=lmpc.GradMethods.ANALYTIC, eps=1e-4, verbose=-1,
            exit_unconverged=False, detach_unconverged=False, n_batch=B,
        )  # fmt: skip
        dyn = _RotorQuad(mg, Jg, B)
        ms, (x, u, _) = _timed(lambda: solver(_start(B), lmpc.QuadCost(Cs, cs), dyn))  # noqa: B023
        fwd.append(ms)
        err = float((u[0].detach() - u_ours).abs().max())
        bwd.append(_timed(x[1].square().sum().backward)[0])
    return {"cold": statistics.median(fwd), "bwd": statistics.median(bwd), "err": err}


def main() -> None:
    """Run every solver and print one markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100, help="closed-loop steps at B = 1, 32")
    ap.add_argument("--steps-512", type=int, default=30, help="closed-loop steps at B = 512")
    ap.add_argument("--pypose-reps", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="few steps, no baselines")
    ap.add_argument("--ours-only", action="store_true", help="no PyPose / mpc.pytorch rows")
    ap.add_argument("--backends", default="auto,torch", help="impc backends, comma-separated")
    args = ap.parse_args()
    torch.set_num_threads(1)
    warnings.filterwarnings("ignore")  # mpc.pytorch's deprecated-torch-API warnings
    steps = {1: args.steps, 32: args.steps, 512: args.steps_512}
    if args.quick:
        steps = {1: 5, 32: 5, 512: 2}
    print(f"# impc MPC benchmark, {datetime.datetime.now().isoformat(timespec='seconds')}")
    print(f"# {platform.node()}, {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cpus, load {os.getloadavg()[0]:.2f}, torch {torch.__version__}, "
          f"torch threads {torch.get_num_threads()}, numba threads {numba.get_num_threads()} "
          f"(solves of B >= {PARALLEL_MIN_BATCH} use them), float64")  # fmt: skip
    print(f"# warm = median over a closed loop of {steps[1]} steps (B = 512: {steps[512]})")
    rows: dict[tuple[str, int], dict[str, float]] = {}
    for backend in args.backends.split(","):
        for B in (1, 32, 512):
            reps, bwd_reps = (5, 20) if B < 512 else (3, 5)
            rows[backend, B] = bench_ours(B, backend, steps[B], reps, bwd_reps)
    pp_r: dict[str, float] | None = None
    notes: list[str] = []
    lk: dict[int, dict[str, float]] = {}
    if not (args.quick or args.ours_only):
        try:
            pp_r = bench_pypose(args.pypose_reps)
        except ImportError as exc:
            notes.append(f"pypose unavailable: {exc}")
        try:
            for B in (1, 32):
                lk[B] = bench_locuslab(B, 2)
        except ImportError as exc:
            notes.append(f"locuslab mpc.pytorch not importable: {exc}")
    print("| solver | B | fwd cold ms | fwd warm ms (iters) | warm ms/problem | bwd ms "
          "| bwd ms/problem | bwd / fwd warm | PyPose cold / this cold "
          "| PyPose cold / this warm |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (backend, B), r in rows.items():
        ratio = (
            f"{pp_r['cold'] / r['cold']:.0f}x | {pp_r['cold'] / r['warm']:.0f}x"
            if pp_r is not None and B == 1
            else "- | -"
        )
        print(f"| impc ({backend}) | {B} | {r['cold']:.2f} | {r['warm']:.2f} ({r['its']:.0f}) "
              f"| {r['warm'] / B:.4f} | {r['bwd']:.2f} | {r['bwd'] / B:.4f} "
              f"| {r['bwd'] / r['warm']:.2f} | {ratio} |")  # fmt: skip
    if pp_r is not None:
        print(f"| PyPose pp.module.MPC (unconstrained) | 1 | {pp_r['cold']:.0f} | (no warm start) "
              f"| - | {pp_r['bwd']:.0f} | - | - | 1x | - |")  # fmt: skip
    for B, r in lk.items():
        ratio = f"{pp_r['cold'] / r['cold']:.1f}x" if pp_r is not None and B == 1 else "-"
        print(f"| locuslab mpc.pytorch | {B} | {r['cold']:.0f} | (not run) | {r['cold'] / B:.2f} "
              f"(cold) | {r['bwd']:.0f} | {r['bwd'] / B:.2f} | - | {ratio} | - |")  # fmt: skip
    for B, r in lk.items():
        print(f"locuslab B={B}: max |Δf₀| vs ours {r['err']:.1e} N (same problem, eps 1e-4)")
    if pp_r is not None:
        a = rows.get(("auto", 1), next(iter(rows.values())))
        print(f"B=1 backward: PyPose {pp_r['bwd']:.0f} ms vs ours {a['bwd']:.2f} ms "
              f"({pp_r['bwd'] / a['bwd']:.0f}x)")  # fmt: skip
    for n in notes:
        print(n)
    print(
        "Quoted, not run: DiffMPC (ICLR 2026, GPU), linear 8-state problem at batch 64: "
        "~0.033 ms forward + ~0.045 ms backward per problem."
    )


if __name__ == "__main__":
    main()
