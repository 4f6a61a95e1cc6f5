"""Rotation conversions agree with scipy and with each other."""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from impc.dynamics import rotation as rot

D = torch.float64


def _euler(n: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    e = torch.rand(n, 3, generator=g, dtype=D) - 0.5
    return e * torch.tensor([6.0, 3.0, 6.0], dtype=D)


def test_euler_matrix_matches_scipy_zyx() -> None:
    e = _euler(200)
    ref = Rotation.from_euler("ZYX", e.numpy()[:, ::-1]).as_matrix()
    assert np.abs(rot.euler_to_matrix(e).numpy() - ref).max() < 1e-14
    assert (rot.matrix_to_euler(rot.euler_to_matrix(e)) - e).abs().max() < 1e-12


def test_quaternion_conversions_are_consistent() -> None:
    e = _euler(200)
    R = rot.euler_to_matrix(e)
    q = rot.matrix_to_quat(R)
    ref = Rotation.from_matrix(R.numpy()).as_quat(scalar_first=True)
    ref *= np.sign(ref[:, :1])
    assert np.abs(q.numpy() - ref).max() < 1e-12
    assert (rot.quat_to_matrix(rot.euler_to_quat(e)) - R).abs().max() < 1e-12
    assert (rot.quat_to_euler(q) - e).abs().max() < 1e-12


def test_exp_log_and_products() -> None:
    g = torch.Generator().manual_seed(1)
    phi = torch.randn(100, 3, generator=g, dtype=D)
    phi = phi / phi.norm(dim=-1, keepdim=True) * 3.0 * torch.rand(100, 1, generator=g, dtype=D)
    R = rot.so3_exp(phi)
    assert np.abs(R.numpy() - Rotation.from_rotvec(phi.numpy()).as_matrix()).max() < 1e-13
    assert (rot.so3_log(R) - phi).abs().max() < 1e-10
    assert (rot.quat_to_matrix(rot.rotvec_to_quat(phi)) - R).abs().max() < 1e-13
    a, b = rot.matrix_to_quat(R[:50]), rot.matrix_to_quat(R[50:])
    assert (rot.quat_to_matrix(rot.quat_multiply(a, b)) - R[:50] @ R[50:]).abs().max() < 1e-13
    tiny = torch.full((1, 3), 1e-9, dtype=D, requires_grad=True)
    rot.so3_exp(tiny).sum().backward()
    assert tiny.grad is not None
    assert torch.isfinite(tiny.grad).all()
