"""PX4 frames (world NED, body FRD) to the project's frames (world ENU, body FLU), once.

PX4 logs vectors in NED (north, east, down) for the world and FRD (forward, right, down)
for the body, and quaternions ``q = (w, x, y, z)`` that rotate FRD body vectors into NED.
The project uses ENU / FLU (DESIGN §2). With the constant rotations

.. math::
    P = R_{ENU \\leftarrow NED} = \\begin{pmatrix}0&1&0\\\\1&0&0\\\\0&0&-1\\end{pmatrix},\\qquad
    F = R_{FRD \\leftarrow FLU} = \\mathrm{diag}(1, -1, -1),

world vectors map as ``v_ENU = P v_NED``, body vectors as ``v_FLU = F v_FRD`` (``F`` is its
own inverse) and attitudes as ``R_ENU_FLU = P R_NED_FRD F``, i.e. in quaternions
``q_ENU_FLU = q_P ⊗ q_NED_FRD ⊗ q_F`` with ``q_P = −(0, 1/√2, 1/√2, 0)`` (π about the
north-east diagonal; the overall sign makes PX4 yaw 90° map to ``+(1, 0, 0, 0)``) and
``q_F = (0, 1, 0, 0)`` (π about x).

Example:
    PX4 yaw 90° (nose east) becomes ENU yaw 0 (body x along world x = east):

    >>> import numpy as np
    >>> q = np.array([[np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]])
    >>> np.round(quat_ned_frd_to_enu_flu(q), 12) + 0.0
    array([[1., 0., 0., 0.]])
"""

from __future__ import annotations

import numpy as np

from impc.arrays import F64

_S = float(np.sqrt(0.5))
_Q_ENU_NED = np.array([0.0, -_S, -_S, 0.0])  # π about (1, 1, 0)/√2, sign: see module doc
_Q_FRD_FLU = np.array([0.0, 1.0, 0.0, 0.0])  # π about x


def _quat_mul(a: F64, b: F64) -> F64:
    """Hamilton product, broadcast over leading dimensions: (..., 4) x (..., 4) -> (..., 4)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        axis=-1,
    )


def vec_ned_to_enu(v: F64) -> F64:
    """World vectors NED -> ENU: (..., 3) -> (..., 3), ``(n, e, d) -> (e, n, -d)``.

    Args:
        v: Positions (m), velocities (m/s), forces (N) ... in NED, shape (..., 3).

    Returns:
        The same quantities in ENU, shape (..., 3), a new float64 array.
    """
    v = np.asarray(v, dtype=np.float64)
    return np.stack((v[..., 1], v[..., 0], -v[..., 2]), axis=-1)


def vec_frd_to_flu(v: F64) -> F64:
    """Body vectors FRD -> FLU: (..., 3) -> (..., 3), ``(x, y, z) -> (x, -y, -z)``.

    Args:
        v: Angular rates (rad/s), specific force (m/s²), torques (N·m) in FRD, shape (..., 3).

    Returns:
        The same quantities in FLU, shape (..., 3), a new float64 array.
    """
    v = np.asarray(v, dtype=np.float64)
    return np.stack((v[..., 0], -v[..., 1], -v[..., 2]), axis=-1)


def quat_ned_frd_to_enu_flu(q: F64) -> F64:
    """PX4 attitude quaternions to project ones: (..., 4) -> (..., 4), scalar first.

    Args:
        q: Unit quaternions ``(w, x, y, z)`` rotating FRD body vectors into NED, (..., 4).

    Returns:
        Unit quaternions rotating FLU body vectors into ENU, (..., 4). The sign follows
        the input sample by sample (no hemisphere flips), so a continuous input series
        stays continuous.
    """
    q = np.asarray(q, dtype=np.float64)
    out = _quat_mul(_quat_mul(np.broadcast_to(_Q_ENU_NED, q.shape), q), _Q_FRD_FLU)
    norm: F64 = np.linalg.norm(out, axis=-1, keepdims=True)
    return out / norm


__all__ = ["quat_ned_frd_to_enu_flu", "vec_frd_to_flu", "vec_ned_to_enu"]
