"""Quaternion and rotation helpers.

Convention, the same on every topic and inside the code: a quaternion is stored as
``(x, y, z, w)`` (scalar last, as ROS and ``scipy.spatial.transform.Rotation`` order it) and
represents the rotation from the body frame (FLU) to the world frame (ENU):
``v_world = R(q) v_body``.
"""

from __future__ import annotations

import math

import numpy as np


def _floats4(q) -> list[float]:
    """The four entries of a quaternion as Python floats (``tolist`` for a float array: the
    same values, cheaper than ``float()`` of each numpy scalar)."""
    if isinstance(q, np.ndarray) and q.dtype == np.float64 and q.shape == (4,):
        return q.tolist()
    return [float(c) for c in q]


def quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix R (body -> world) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = _floats4(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) with w >= 0 of a rotation matrix (Shepperd's method)."""
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = np.asarray(R, dtype=float).tolist()
    tr = m00 + m11 + m22
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w = 0.25 * s
        x = (m21 - m12) / s
        y = (m02 - m20) / s
        z = (m10 - m01) / s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        w = (m21 - m12) / s
        x = 0.25 * s
        y = (m01 + m10) / s
        z = (m02 + m20) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        w = (m02 - m20) / s
        x = (m01 + m10) / s
        y = 0.25 * s
        z = (m12 + m21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        w = (m10 - m01) / s
        x = (m02 + m20) / s
        y = (m12 + m21) / s
        z = 0.25 * s
    q = np.array([x, y, z, w])
    q /= math.sqrt(q.dot(q))  # np.linalg.norm(q), bit for bit
    return -q if q[3] < 0 else q


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (x) b, both (x, y, z, w)."""
    ax, ay, az, aw = a.tolist() if isinstance(a, np.ndarray) else a
    bx, by, bz, bw = b.tolist() if isinstance(b, np.ndarray) else b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion."""
    x, y, z, w = q.tolist() if isinstance(q, np.ndarray) else q
    return np.array([-x, -y, -z, w])


def quat_from_yaw(yaw: float) -> np.ndarray:
    """Quaternion of a rotation by ``yaw`` [rad] about the world z axis (up)."""
    return np.array([0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)])


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion of the ZYX (yaw-pitch-roll) Euler angles [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy,
        ]
    )


def euler_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) [rad] of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(c) for c in q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    sp = max(-1.0, min(1.0, 2 * (w * y - z * x)))
    pitch = math.asin(sp)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def yaw_from_quat(q: np.ndarray) -> float:
    """Heading [rad] of the body x axis projected on the world xy plane."""
    x, y, z, w = _floats4(q)
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def quat_exp(phi: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the rotation vector ``phi`` [rad]."""
    x, y, z = phi.tolist() if isinstance(phi, np.ndarray) and phi.shape == (3,) else (
        float(phi[0]), float(phi[1]), float(phi[2]))
    th2 = x * x + y * y + z * z
    th = math.sqrt(th2)
    # sin(th/2)/th, with its Taylor series near zero
    s = 0.5 - th2 / 48.0 if th < 1e-4 else math.sin(0.5 * th) / th
    return np.array([s * x, s * y, s * z, math.cos(0.5 * th)])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vector [rad] (angle <= pi) of the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = _floats4(q)
    if w < 0.0:
        x, y, z, w = -x, -y, -z, -w
    n = math.sqrt(x * x + y * y + z * z)
    if n < 1e-12:
        k = 2.0 / w if w > 0.0 else 0.0
    else:
        k = 2.0 * math.atan2(n, w) / n
    return np.array([k * x, k * y, k * z])
