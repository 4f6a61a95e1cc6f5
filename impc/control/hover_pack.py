"""The hover problem :class:`~impc.control.mpc.MPC` packs once and re-solves as the state moves.

In a receding-horizon loop every call of ``MPC.forward`` with the default references and
weights builds the same problem but for three things: the initial state, the position the
hover reference holds (the initial one) and the warm start. Where the numba solver runs the
call (float64 CPU, no gradient), building it again is most of the call at small batch:
argument checks, the hover reference, :func:`~impc.control.problem.build_problem` and
:func:`~impc.control.ilqr.numba_backend.pack` cost about twice the warm kernel at B = 1.

:class:`HoverPack` keeps the kernel's arrays of such a call and writes only those three
things into them. They are copies of the values the module would rebuild, so a solution
is the module's rebuilt one to the bit (tests). The module keeps one, and re-packs when the
batch size, the mass, the inertia or the config changes.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from impc.arrays import F64
from impc.control.ilqr.numba_backend import Packed, run_packed
from impc.control.ilqr.result import SolveResult


def _same(a: Tensor, b: Tensor) -> bool:
    return a.dtype == b.dtype and a.device == b.device and torch.equal(a, b)


class HoverPack:
    """One batch's packed hover problem, for the mass and inertia it was built with.

    Args:
        packed: :func:`~impc.control.ilqr.numba_backend.pack` of the problem (copied: its
            arrays may be views of the caller's tensors).
        mass_kg: the mass the problem was built from, as the caller passed it.
        inertia_kgm2: the inertia, as passed.
        config: the module's config (compared by identity, as its constants are).
    """

    def __init__(
        self, packed: Packed, mass_kg: Tensor, inertia_kgm2: Tensor, config: object
    ) -> None:
        bodies = tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in packed.bodies)
        self.packed = Packed(
            tuple(np.array(a) for a in packed.data),  # type: ignore[arg-type]
            bodies,  # type: ignore[arg-type]
            packed.params,
        )
        self._mass = mass_kg.detach().clone()
        self._inertia = inertia_kgm2.detach().clone()
        self._config = config

    @property
    def batch(self) -> int:
        """B of the packed problem."""
        return int(self.packed.data[0].shape[0])

    def fits(self, x_init: Tensor, mass_kg: Tensor, inertia_kgm2: Tensor, config: object) -> bool:
        """Whether a call with these arguments builds this problem (up to the state)."""
        return (
            config is self._config
            and x_init.dim() == 2
            and tuple(x_init.shape) == (self.batch, 12)
            and _same(mass_kg, self._mass)
            and _same(inertia_kgm2, self._inertia)
        )

    def solve(self, x_init: Tensor, v_init: Tensor) -> SolveResult:
        """Solve from ``x_init`` (B, 12), warm-started from ``v_init`` (N, B, 4).

        Raises:
            ValueError: ``x_init`` holds a non-finite value (the module's message).
        """
        x_np: F64 = x_init.detach().numpy()
        if not np.isfinite(x_np).all():
            raise ValueError("x_init: contains non-finite values")
        x0, nu_ref, x_ref_N, v0 = (self.packed.data[i] for i in (0, 3, 6, 10))
        x0[...] = x_np
        nu_ref[:, :, 0:3] = x_np[:, None, 0:3]  # the hover reference holds the position
        x_ref_N[:, 0:3] = x_np[:, 0:3]
        v0[...] = v_init.detach().numpy().transpose(1, 0, 2)  # (N, B, 4) -> (B, N, 4)
        return run_packed(self.packed)


__all__ = ["HoverPack"]
