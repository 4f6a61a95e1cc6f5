"""Rotations in torch, batched over leading dimensions, any float dtype, differentiable.

Conventions (DESIGN §2): ``R`` maps body vectors to world, ``v_W = R v_B``. Euler angles are
3-2-1 (ZYX intrinsic): ``R = Rz(ψ) Ry(θ) Rx(φ)``. Quaternions are scalar first ``(w, x, y, z)``.
"""

from __future__ import annotations

import torch
from torch import Tensor


def hat(v: Tensor) -> Tensor:
    """Skew-symmetric matrix of ``v``: (..., 3) -> (..., 3, 3), ``hat(a) b = a × b``."""
    x, y, z = v.unbind(-1)
    o = torch.zeros_like(x)
    return torch.stack(
        (torch.stack((o, -z, y), -1), torch.stack((z, o, -x), -1), torch.stack((-y, x, o), -1)),
        -2,
    )


def euler_to_matrix(euler: Tensor) -> Tensor:
    """3-2-1 Euler angles (..., 3) [φ, θ, ψ] -> rotation matrix (..., 3, 3) body->world."""
    phi, theta, psi = euler.unbind(-1)
    cf, sf = torch.cos(phi), torch.sin(phi)
    ct, st = torch.cos(theta), torch.sin(theta)
    cp, sp = torch.cos(psi), torch.sin(psi)
    r0 = torch.stack((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf), -1)
    r1 = torch.stack((sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf), -1)
    r2 = torch.stack((-st, ct * sf, ct * cf), -1)
    return torch.stack((r0, r1, r2), -2)


def matrix_to_euler(R: Tensor) -> Tensor:
    """Rotation matrix (..., 3, 3) -> 3-2-1 Euler angles (..., 3), θ in [-π/2, π/2]."""
    phi = torch.atan2(R[..., 2, 1], R[..., 2, 2])
    theta = torch.asin(torch.clamp(-R[..., 2, 0], -1.0, 1.0))
    psi = torch.atan2(R[..., 1, 0], R[..., 0, 0])
    return torch.stack((phi, theta, psi), -1)


def quat_to_matrix(q: Tensor) -> Tensor:
    """Unit quaternion (..., 4) (w, x, y, z) -> rotation matrix (..., 3, 3)."""
    q = q / q.norm(dim=-1, keepdim=True)
    w, x, y, z = q.unbind(-1)
    r0 = torch.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), -1)
    r1 = torch.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), -1)
    r2 = torch.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1)
    return torch.stack((r0, r1, r2), -2)


def matrix_to_quat(R: Tensor) -> Tensor:
    """Rotation matrix (..., 3, 3) -> unit quaternion (..., 4) (w, x, y, z) with w >= 0.

    Shepperd's method: picks the numerically largest of the four candidate pivots.
    """
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cands = torch.stack((tr, m00, m11, m22), -1)
    idx = cands.argmax(-1, keepdim=True)
    # Four candidate quaternions, each well conditioned when its pivot is the largest.
    s0 = torch.sqrt(torch.clamp(1 + tr, min=1e-12)) * 2
    q0 = torch.stack(
        (
            0.25 * s0,
            (R[..., 2, 1] - R[..., 1, 2]) / s0,
            (R[..., 0, 2] - R[..., 2, 0]) / s0,
            (R[..., 1, 0] - R[..., 0, 1]) / s0,
        ),
        -1,
    )
    s1 = torch.sqrt(torch.clamp(1 + m00 - m11 - m22, min=1e-12)) * 2
    q1 = torch.stack(
        (
            (R[..., 2, 1] - R[..., 1, 2]) / s1,
            0.25 * s1,
            (R[..., 0, 1] + R[..., 1, 0]) / s1,
            (R[..., 0, 2] + R[..., 2, 0]) / s1,
        ),
        -1,
    )
    s2 = torch.sqrt(torch.clamp(1 + m11 - m00 - m22, min=1e-12)) * 2
    q2 = torch.stack(
        (
            (R[..., 0, 2] - R[..., 2, 0]) / s2,
            (R[..., 0, 1] + R[..., 1, 0]) / s2,
            0.25 * s2,
            (R[..., 1, 2] + R[..., 2, 1]) / s2,
        ),
        -1,
    )
    s3 = torch.sqrt(torch.clamp(1 + m22 - m00 - m11, min=1e-12)) * 2
    q3 = torch.stack(
        (
            (R[..., 1, 0] - R[..., 0, 1]) / s3,
            (R[..., 0, 2] + R[..., 2, 0]) / s3,
            (R[..., 1, 2] + R[..., 2, 1]) / s3,
            0.25 * s3,
        ),
        -1,
    )
    allq = torch.stack((q0, q1, q2, q3), -2)
    q = torch.gather(allq, -2, idx.unsqueeze(-1).expand(*idx.shape[:-1], 1, 4)).squeeze(-2)
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[..., :1] < 0, -q, q)


def euler_to_quat(euler: Tensor) -> Tensor:
    """3-2-1 Euler angles (..., 3) -> quaternion (..., 4) (w, x, y, z)."""
    h = 0.5 * euler
    cf, sf = torch.cos(h[..., 0]), torch.sin(h[..., 0])
    ct, st = torch.cos(h[..., 1]), torch.sin(h[..., 1])
    cp, sp = torch.cos(h[..., 2]), torch.sin(h[..., 2])
    return torch.stack(
        (
            cf * ct * cp + sf * st * sp,
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
        ),
        -1,
    )


def quat_to_euler(q: Tensor) -> Tensor:
    """Quaternion (..., 4) (w, x, y, z) -> 3-2-1 Euler angles (..., 3)."""
    return matrix_to_euler(quat_to_matrix(q))


def quat_multiply(a: Tensor, b: Tensor) -> Tensor:
    """Hamilton product ``a ⊗ b`` of quaternions (..., 4) (w, x, y, z)."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        -1,
    )


def so3_exp(phi: Tensor) -> Tensor:
    """Exponential map: rotation vector (..., 3) -> rotation matrix (..., 3, 3) (Rodrigues).

    Uses a Taylor expansion below 1e-4 rad so that gradients stay finite at zero.
    """
    theta2 = (phi * phi).sum(-1, keepdim=True).unsqueeze(-1)
    theta = torch.sqrt(torch.clamp(theta2, min=1e-30))
    small = theta2 < 1e-8
    a = torch.where(small, 1 - theta2 / 6 + theta2 * theta2 / 120, torch.sin(theta) / theta)
    b = torch.where(
        small, 0.5 - theta2 / 24 + theta2 * theta2 / 720, (1 - torch.cos(theta)) / theta2
    )
    K = hat(phi)
    eye = torch.eye(3, dtype=phi.dtype, device=phi.device).expand_as(K)
    return eye + a * K + b * (K @ K)


def so3_log(R: Tensor) -> Tensor:
    """Logarithm map: rotation matrix (..., 3, 3) -> rotation vector (..., 3), angle < π."""
    return quat_to_rotvec(matrix_to_quat(R))


def quat_to_rotvec(q: Tensor) -> Tensor:
    """Quaternion (..., 4) (w, x, y, z) -> rotation vector (..., 3) of angle in [0, π]."""
    q = torch.where(q[..., :1] < 0, -q, q)
    w = q[..., 0:1]
    v = q[..., 1:]
    s = v.norm(dim=-1, keepdim=True)
    angle = 2 * torch.atan2(s, w)
    scale = torch.where(
        s > 1e-12, angle / torch.clamp(s, min=1e-12), 2.0 / torch.clamp(w, min=1e-12)
    )
    return v * scale


def rotvec_to_quat(phi: Tensor) -> Tensor:
    """Rotation vector (..., 3) -> quaternion (..., 4) (w, x, y, z)."""
    theta2 = (phi * phi).sum(-1, keepdim=True)
    theta = torch.sqrt(torch.clamp(theta2, min=1e-30))
    small = theta2 < 1e-8
    k = torch.where(small, 0.5 - theta2 / 48, torch.sin(0.5 * theta) / theta)
    w = torch.where(small, 1 - theta2 / 8, torch.cos(0.5 * theta))
    return torch.cat((w, k * phi), -1)


__all__ = [
    "euler_to_matrix",
    "euler_to_quat",
    "hat",
    "matrix_to_euler",
    "matrix_to_quat",
    "quat_multiply",
    "quat_to_euler",
    "quat_to_matrix",
    "quat_to_rotvec",
    "rotvec_to_quat",
    "so3_exp",
    "so3_log",
]
