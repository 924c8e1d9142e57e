"""Quaternions and frames, written once for floats, numpy arrays and CasADi symbols alike.

Conventions (docs/design.md): ``q_LB = (q0, q1, q2, q3)``, scalar first, Hamilton product, rotates
body vectors into the landing frame, ``v_L = q_LB * v_B * conj(q_LB)``. The landing frame L has Z_l
up from the surface; body X_b is the longitudinal (thrust) axis. Upright, X_b = Z_l and, as the
paper chooses the LCS, X_l and Y_l are the directions of Y_b and Z_b.
"""

from __future__ import annotations

import numpy as np


def quat_multiply(a, b):
    """Hamilton product ``a * b`` of two 4-sequences (floats, arrays or CasADi scalars)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


def dcm_from_quat(q):
    """Rotation matrix R_LB (rows of L components) of ``q_LB`` as a 3x3 nested tuple."""
    q0, q1, q2, q3 = q
    return (
        (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
        (2 * (q1 * q2 + q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 - q0 * q1)),
        (2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3),
    )


def rotate(q, v):
    """Return ``R(q) v`` as a 3-tuple: a body vector expressed in the landing frame."""
    r = dcm_from_quat(q)
    return tuple(r[i][0] * v[0] + r[i][1] * v[1] + r[i][2] * v[2] for i in range(3))


def quat_from_dcm(r: np.ndarray) -> np.ndarray:
    """Quaternion (scalar first, q0 >= 0) of a proper rotation matrix R_LB (Shepperd's method)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    k = int(np.argmax([tr, r[0, 0], r[1, 1], r[2, 2]]))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    q = np.array(q)
    return q if q[0] >= 0 else -q


R_LB_UPRIGHT = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
"""Upright attitude: X_b -> Z_l, Y_b -> X_l, Z_b -> Y_l (columns are body axes in L)."""

Q_LB_UPRIGHT = quat_from_dcm(R_LB_UPRIGHT)
"""``q_LB`` of the upright attitude, (0.5, -0.5, -0.5, -0.5)."""


def quat_from_axis_angle(axis, angle_rad: float) -> np.ndarray:
    """Quaternion of a rotation by ``angle_rad`` about the unit 3-vector ``axis``."""
    axis = np.asarray(axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle_rad / 2)], np.sin(angle_rad / 2) * axis])


def tilted_attitude(tilt_rad: float, azimuth_rad: float = 0.0) -> np.ndarray:
    """Return ``q_LB`` with the thrust axis X_b tilted from Z_l by ``tilt_rad``.

    The tilt is towards the azimuth ``azimuth_rad`` (from X_l towards Y_l): thrust tilted there
    accelerates the lander there.
    """
    axis_L = np.array([-np.sin(azimuth_rad), np.cos(azimuth_rad), 0.0])
    tilt = quat_from_axis_angle(axis_L, tilt_rad)
    return np.array(quat_multiply(tilt, Q_LB_UPRIGHT))


def tilt_rad(q) -> np.ndarray:
    """[rad] angle of X_b from the vertical Z_l; ``q`` has its 4 components on the last axis."""
    q = np.asarray(q, dtype=float)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    # R[2,0] = 2 (q1 q3 - q0 q2) is the Z_l component of X_b.
    cos_tilt = 2.0 * (q1 * q3 - q0 * q2)
    return np.arccos(np.clip(cos_tilt / np.sum(q * q, axis=-1), -1.0, 1.0))
