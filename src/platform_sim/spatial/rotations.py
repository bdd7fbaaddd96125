"""Rotation matrices, quaternions and the Euler angles of docs/conventions.md §10.

The platform's orientation is R = Rz(yaw) Ry(pitch) Rx(roll) (angles in radians here;
files and printed output show degrees). Quaternions are (w, x, y, z), MuJoCo's order.
Every function takes arrays with any leading shape: angles (...,), matrices (..., 3, 3),
quaternions (..., 4), vectors (..., 3).
"""

from __future__ import annotations

import math

import numpy as np

Z = np.array([0.0, 0.0, 1.0])


def cross(a, b) -> np.ndarray:
    """a × b over the last axis (``np.cross`` without its axis handling, which costs
    more than the product for the small arrays here)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], -1)


def skew(v) -> np.ndarray:
    """The cross-product matrix [v]× (so that [v]× w = v × w), shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def axis_angle(axis, angle) -> np.ndarray:
    """The rotation by ``angle`` [rad] about the unit vector ``axis`` (Rodrigues)."""
    axis, angle = np.asarray(axis, dtype=float), np.asarray(angle, dtype=float)
    K = skew(axis)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def exp_map(v) -> np.ndarray:
    """The rotation matrix of the rotation vector v [rad], shape (..., 3) → (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    th = np.linalg.norm(v, axis=-1)
    safe = np.where(th > 0, th, 1.0)
    K = skew(v / safe[..., None])
    s, c = np.sin(th)[..., None, None], np.cos(th)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def rot_x(a) -> np.ndarray:
    return axis_angle([1.0, 0.0, 0.0], a)


def rot_y(a) -> np.ndarray:
    return axis_angle([0.0, 1.0, 0.0], a)


def rot_z(a) -> np.ndarray:
    return axis_angle(Z, a)


def from_euler(roll, pitch, yaw) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad] (docs/conventions.md §10)."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def to_euler(R) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(roll, pitch, yaw) [rad] of R = Rz(yaw) Ry(pitch) Rx(roll), pitch in [−90°, 90°]."""
    R = np.asarray(R, dtype=float)
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    pitch = np.arcsin(np.clip(-R[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return roll, pitch, yaw


def tilt(R) -> np.ndarray:
    """The angle of the platform's normal from the vertical, acos(R_zz) [rad]."""
    return np.arccos(np.clip(np.asarray(R, dtype=float)[..., 2, 2], -1.0, 1.0))


def tilted(tilt_angle, azimuth, yaw) -> np.ndarray:
    """Rz(yaw) · (a turn by ``tilt_angle`` about the horizontal axis at ``azimuth``) [rad]:
    the orientations of the conditioning map (its tilt is ``tilt_angle``)."""
    tilt_angle, azimuth = np.broadcast_arrays(np.asarray(tilt_angle, float), np.asarray(azimuth, float))
    axis = np.stack([np.cos(azimuth), np.sin(azimuth), np.zeros_like(azimuth)], -1)
    return rot_z(yaw) @ axis_angle(axis, tilt_angle)


def quat_to_matrix(q) -> np.ndarray:
    """The rotation of the quaternion q = (w, x, y, z) (normalized here)."""
    q = np.asarray(q, dtype=float)
    q = q / np.sqrt(np.sum(q * q, axis=-1, keepdims=True))
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[..., 1, 0], R[..., 1, 1], R[..., 1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[..., 2, 0], R[..., 2, 1], R[..., 2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quat(R) -> np.ndarray:
    """The quaternion (w, x, y, z), w ≥ 0, of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 4))
    for k, m in enumerate(flat.tolist()):  # Python floats: numpy scalars cost more here
        (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
        tr = m00 + m11 + m22
        i = max(range(4), key=(tr, m00, m11, m22).__getitem__)
        if i == 0:
            s = 2 * math.sqrt(1 + tr)
            q = [s / 4, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s]
        elif i == 1:
            s = 2 * math.sqrt(1 + m00 - m11 - m22)
            q = [(m21 - m12) / s, s / 4, (m01 + m10) / s, (m02 + m20) / s]
        elif i == 2:
            s = 2 * math.sqrt(1 + m11 - m00 - m22)
            q = [(m02 - m20) / s, (m01 + m10) / s, s / 4, (m12 + m21) / s]
        else:
            s = 2 * math.sqrt(1 + m22 - m00 - m11)
            q = [(m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, s / 4]
        out[k] = q if q[0] >= 0 else [-v for v in q]
    return out.reshape(R.shape[:-2] + (4,))


def quat_rate(q, omega_body) -> np.ndarray:
    """q̇ = ½ q ⊗ (0, ω) for the body-frame angular velocity ω [rad/s]."""
    w, x, y, z = (np.asarray(q, dtype=float)[..., k] for k in range(4))
    ox, oy, oz = (np.asarray(omega_body, dtype=float)[..., k] for k in range(3))
    return 0.5 * np.stack([
        -x * ox - y * oy - z * oz,
        w * ox + y * oz - z * oy,
        w * oy - x * oz + z * ox,
        w * oz + x * oy - y * ox,
    ], -1)
