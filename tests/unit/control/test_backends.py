"""The backend registry, the one selection rule, and one test per listed backend difference."""

from __future__ import annotations

import itertools

import pytest
import torch

from impc.control import MPC, GradMode, ILQRConfig, MPCConfig
from impc.control.ilqr import numba_backend, torch_backend
from impc.control.ilqr.backend import BACKENDS, DIFFERENCES, select_backend
from impc.control.ilqr.numba_settings import N_SCALARS, pack_settings
from impc.dynamics.vehicle import VehicleParams

from .conftest import random_problem, select_problems, tilted

F64 = torch.float64


def _old_rule(
    backend: str, dtype: torch.dtype, dev: torch.device, grad: bool, mode: GradMode
) -> str:
    """What ``MPC._use_numba`` answered before the registry ("error": its ValueError)."""
    if backend == "torch":
        return "torch"
    if dtype == torch.float64 and dev.type == "cpu" and (not grad or mode is GradMode.IMPLICIT):
        return "numba"
    return "error" if backend == "numba" else "torch"


def test_registry_names() -> None:
    assert set(BACKENDS) == {"torch", "numba"}
    assert BACKENDS["torch"] is torch_backend.torch_solve
    assert BACKENDS["numba"] is numba_backend.numba_solve


def test_select_backend_is_the_old_rule() -> None:
    """Every (request, dtype, device, grad, mode): the old answer or its error."""
    for requested, dtype, dev, needs_grad, mode in itertools.product(
        ("auto", "torch", "numba"),
        (torch.float32, torch.float64, torch.float16),
        (torch.device("cpu"), torch.device("cuda"), torch.device("meta")),
        (False, True),
        tuple(GradMode),
    ):
        old = _old_rule(requested, dtype, dev, needs_grad, mode)
        if old == "error":
            text = f"needs float64 CPU tensors .* \\(got {dtype}, {dev.type}, {mode.name}\\)"
            with pytest.raises(ValueError, match=text):
                select_backend(requested, dtype, dev, needs_grad, mode)  # type: ignore[arg-type]
        else:
            assert select_backend(requested, dtype, dev, needs_grad, mode) == old  # type: ignore[arg-type]


@pytest.mark.parametrize("batch", [1, 8, 16])
def test_mpc_runs_the_selected_backend(
    batch: int, truth: tuple[torch.Tensor, torch.Tensor], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Through ``MPC.forward``: the backend that runs is the old rule's, at any batch size
    (which the rule never reads; it only picks numba's serial or threaded kernel)."""
    ran: list[str] = []
    for name in ("torch", "numba"):
        solver = BACKENDS[name]
        monkeypatch.setitem(BACKENDS, name, lambda *a, _n=name, _s=solver: ran.append(_n) or _s(*a))
    mass, J = truth
    for dtype, needs_grad, mode in itertools.product(
        (torch.float64, torch.float32), (False, True), (GradMode.IMPLICIT, GradMode.ONE_STEP)
    ):
        mpc = MPC(VehicleParams(), MPCConfig(horizon=5, grad_mode=mode, warm_start=False))
        m = mass.to(dtype).clone().requires_grad_(needs_grad)
        mpc(tilted(10.0, batch).to(dtype), m, J.to(dtype))
        expect = _old_rule("auto", dtype, torch.device("cpu"), needs_grad, mode)
        if needs_grad and mode is not GradMode.IMPLICIT:  # torch iterates, replayed in place
            assert (ran, expect) == ([], "torch"), (dtype, mode)
        else:
            assert ran.pop() == expect, (dtype, needs_grad, mode)
        assert not ran


def test_pack_settings_carries_every_field() -> None:
    cfg = ILQRConfig(max_iterations=7, qp_max_iterations=9, alphas_fallback=(0.3,))
    packed = pack_settings(cfg)
    assert packed.scalars.shape == (N_SCALARS,)
    scalars = (cfg.max_iterations, cfg.tol_step, cfg.reg_init, cfg.reg_min, cfg.reg_max,
               cfg.reg_factor, cfg.armijo, cfg.armijo_noise, cfg.qp_max_iterations, cfg.qp_tol,
               cfg.qp_armijo)  # fmt: skip
    assert tuple(packed.scalars) == scalars
    assert tuple(packed.alphas) == (1.0, 0.3)
    assert tuple(packed.qp_steps) == cfg.qp_steps


def test_every_difference_has_a_test() -> None:
    names = {d.name for d in DIFFERENCES}
    assert names == {
        n.removeprefix("test_difference_") for n in globals() if n.startswith("test_difference_")
    }


def test_difference_dtype_device(truth: tuple[torch.Tensor, torch.Tensor]) -> None:
    problem, v_init = random_problem(2, 15.0, "rotor", seed=1)
    cfg = ILQRConfig()
    with pytest.raises(ValueError, match="float64"):
        numba_backend.solve(problem, v_init.float(), cfg)
    mass, J = truth
    sol = MPC(VehicleParams(), MPCConfig(backend="torch"))(
        tilted(10.0).float(), mass.float(), J.float()
    )
    assert sol.u.dtype == torch.float32
    assert (
        select_backend("auto", torch.float32, torch.device("cpu"), False, GradMode.IMPLICIT)
        == "torch"
    )


def test_difference_grad_modes() -> None:
    cpu = torch.device("cpu")
    for mode in GradMode:
        expect = "numba" if mode is GradMode.IMPLICIT else "torch"
        assert select_backend("auto", F64, cpu, True, mode) == expect
        assert select_backend("auto", F64, cpu, False, mode) == "numba"
    with pytest.raises(ValueError, match="IMPLICIT"):
        select_backend("numba", F64, cpu, True, GradMode.UNROLL)
    # agreement of the IMPLICIT gradients through both backends:
    # test_numba_backend.py::test_implicit_gradients_equal_through_both_backends


def test_difference_history() -> None:
    problem, v_init = random_problem(2, 20.0, "rotor", seed=2)
    cfg = ILQRConfig()
    with torch.no_grad():
        ref = torch_backend.solve(problem, v_init, cfg, record=True)
    fast = numba_backend.solve(problem, v_init, cfg)
    assert len(ref.history) == ref.iterations > 0
    assert fast.history == []
    assert fast.iterations == ref.iterations


def test_difference_side_after_convergence() -> None:
    """Problem 0 converges at iteration 0, the others later: numba's side of problem 0 is the
    one it has alone; here torch's (its last batch pass, λ grown) agrees with it."""
    problem, v_init = random_problem(3, 20.0, "rotor", seed=11, random_weights=False)
    tight = torch_backend.solve(problem, v_init, ILQRConfig(tol_step=1e-10, max_iterations=100))
    warm = v_init.clone()
    warm[:, 0] = tight.v[:, 0]
    cfg = ILQRConfig()
    fast = numba_backend.solve(problem, warm, cfg)
    alone = numba_backend.solve(select_problems(problem, [0]), warm[:, :1], cfg)
    assert alone.iterations == 0 < fast.iterations
    assert torch.equal(fast.side[:, 0], alone.side[:, 0])
    assert int((fast.side[:, 0] != 0).sum()) > 0
    ref = torch_backend.solve(problem, warm, cfg)
    assert torch.equal(ref.side, fast.side)
    assert torch.equal(ref.converged, fast.converged)


@pytest.mark.parametrize("max_iterations", [1, 3])
def test_difference_not_positive_definite(max_iterations: int) -> None:
    """Negative control weights: Q_vv + λI is indefinite for the first iterations; both
    backends reject every step (cost and controls unchanged, not converged)."""
    problem, v_init = random_problem(2, 15.0, "none", seed=3, random_weights=False)
    C = problem.C.clone()
    C[..., 12:, 12:] = -10.0 * torch.eye(4, dtype=F64)
    problem = problem._replace(C=C)
    cfg = ILQRConfig(max_iterations=max_iterations)
    ref = torch_backend.solve(problem, v_init, cfg)
    fast = numba_backend.solve(problem, v_init, cfg)
    start = torch_backend.solve(problem, v_init, ILQRConfig(max_iterations=1, reg_init=1e-6))
    for res in (ref, fast):
        assert res.iterations == max_iterations
        assert not bool(res.converged.any())
        assert torch.equal(res.v, v_init)
        assert torch.allclose(res.cost, start.cost, rtol=1e-12, atol=0)
