"""The one place where MuJoCo's z-up world meets the aerospace convention (SPEC sec. 2).

Aerospace side: inertial NED (x north/forward, y east/right, z down) with its origin at the
motion reference point (pilot head) in the neutral pose; platform body axes x forward,
y right, z down; attitude as ZYX Euler angles (roll, pitch, yaw).

MuJoCo side: world z up, x forward, y left, origin at the base frame's origin (the centre of
the base, ``bench.platform.geometry``; the centroid of the base joints of a semi-regular
layout). The
platform body's MuJoCo frame has its origin at the reference point and axes x forward,
y left, z up. Both are related by the 180 deg rotation about x, ``M = diag(1, -1, -1)``
(a proper rotation, det +1):

    p_mj = M (p_ned - B0),      R_mj = M R_ned M

with ``B0`` the base frame's origin in NED. The pilot site is rotated by the same ``M``
relative to the platform body, so its own axes are x forward, y right, z down and MuJoCo's
accelerometer and gyro there read specific force and body rate in aerospace axes.
"""

from __future__ import annotations

import numpy as np

from bench.physics.geometry import Geometry

M = np.diag([1.0, -1.0, -1.0])
# quaternion (w, x, y, z) of M: 180 deg about x
M_QUAT = (0.0, 1.0, 0.0, 0.0)


def base_centroid_ned(geom: Geometry) -> np.ndarray:
    """The base frame's origin (semi-regular layout: the centroid of the base joints) in the
    NED frame [m] (origin: neutral reference point)."""
    return np.array([0.0, 0.0, geom.neutral_height_m]) - np.asarray(geom.pilot_offset_m)


def ned_to_mj(p_ned, geom: Geometry) -> np.ndarray:
    """NED point(s) (..., 3) [m] -> MuJoCo world point(s)."""
    return (np.asarray(p_ned, float) - base_centroid_ned(geom)) @ M  # M symmetric


def mj_to_ned(p_mj, geom: Geometry) -> np.ndarray:
    """MuJoCo world point(s) (..., 3) [m] -> NED point(s)."""
    return np.asarray(p_mj, float) @ M + base_centroid_ned(geom)


def quat_to_mat(q) -> np.ndarray:
    """Unit quaternion(s) (..., 4) in MuJoCo order (w, x, y, z) -> rotation matrices."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def euler_zyx(R) -> np.ndarray:
    """Body-to-inertial matrix/matrices (..., 3, 3) -> (roll, pitch, yaw) [rad], ZYX.

    Inverse of ``cwa.frames.L_IS`` for |pitch| < 90 deg.
    """
    R = np.asarray(R, float)
    phi = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    theta = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    psi = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([phi, theta, psi], axis=-1)


def pose_from_free_qpos(qpos7, geom: Geometry) -> tuple[np.ndarray, np.ndarray]:
    """Platform free-joint qpos (..., 7) = (pos_mj, quat_mj) -> (S_I [m], beta_S [rad])."""
    qpos7 = np.asarray(qpos7, float)
    S_I = mj_to_ned(qpos7[..., :3], geom)
    R_ned = M @ quat_to_mat(qpos7[..., 3:7]) @ M
    return S_I, euler_zyx(R_ned)


def mat_to_quat(R) -> np.ndarray:
    """One rotation matrix (3, 3) -> quaternion (w, x, y, z), w >= 0."""
    import math

    R = np.asarray(R, float)
    tr = np.trace(R)
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k]) * 2
        q = [0.0] * 4
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.array(q)
    return q if q[0] >= 0 else -q
