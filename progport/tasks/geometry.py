"""Rigid poses on the table: (position, quaternion xyzw) tuples as PyBullet uses them, plus yaw helpers.

Everything here is pure numpy so tasks, rewards and oracles can do pose algebra without a client.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
Pose = tuple[Vec3, Quat]

IDENTITY_QUAT: Quat = (0.0, 0.0, 0.0, 1.0)


def yaw_quat(yaw: float) -> Quat:
    """Quaternion (xyzw) of a rotation by ``yaw`` radians about the world z axis."""
    half = 0.5 * float(yaw)
    return (0.0, 0.0, math.sin(half), math.cos(half))


def quat_yaw(quat: npt.ArrayLike) -> float:
    """Yaw (rotation about z, radians in (-pi, pi]) of a quaternion xyzw."""
    x, y, z, w = (float(c) for c in np.asarray(quat, dtype=np.float64))
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def make_pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    """Pose at (x, y, z) rotated by ``yaw`` about z."""
    return ((float(x), float(y), float(z)), yaw_quat(yaw))


def quat_matrix(quat: npt.ArrayLike) -> np.ndarray:
    """3x3 rotation matrix of a quaternion xyzw."""
    x, y, z, w = np.asarray(quat, dtype=np.float64)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_multiply(a: npt.ArrayLike, b: npt.ArrayLike) -> Quat:
    """Hamilton product a * b of two quaternions xyzw."""
    ax, ay, az, aw = np.asarray(a, dtype=np.float64)
    bx, by, bz, bw = np.asarray(b, dtype=np.float64)
    return (
        float(aw * bx + ax * bw + ay * bz - az * by),
        float(aw * by - ax * bz + ay * bw + az * bx),
        float(aw * bz + ax * by - ay * bx + az * bw),
        float(aw * bw - ax * bx - ay * by - az * bz),
    )


def invert(pose: Pose) -> Pose:
    """Inverse of a rigid transform."""
    pos, quat = pose
    conj = (-quat[0], -quat[1], -quat[2], quat[3])
    rotated = quat_matrix(conj) @ np.asarray(pos, dtype=np.float64)
    return ((float(-rotated[0]), float(-rotated[1]), float(-rotated[2])), conj)


def multiply(a: Pose, b: Pose) -> Pose:
    """Composition a * b (apply b in a's frame)."""
    pos = np.asarray(a[0], dtype=np.float64) + quat_matrix(a[1]) @ np.asarray(b[0], dtype=np.float64)
    return ((float(pos[0]), float(pos[1]), float(pos[2])), quat_multiply(a[1], b[1]))


def apply(pose: Pose, points: npt.ArrayLike) -> np.ndarray:
    """Transform points (N, 3) from the pose's frame into the world frame."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return pts @ quat_matrix(pose[1]).T + np.asarray(pose[0], dtype=np.float64)


def yaw_difference(a: float, b: float, symmetry: float = 2 * math.pi) -> float:
    """Smallest absolute yaw difference between ``a`` and ``b`` modulo ``symmetry`` (0 = any yaw matches)."""
    if symmetry <= 0:
        return 0.0
    diff = abs(a - b) % symmetry
    return float(min(diff, symmetry - diff))


def wrap_angle(angle: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return float((angle + math.pi) % (2 * math.pi) - math.pi)


@dataclass(frozen=True)
class Region:
    """An oriented box on the table: ``pose`` is its centre (yaw only), ``size`` its full extents (m)."""

    pose: Pose
    size: Vec3

    def contains(self, points: npt.ArrayLike, z_max: float | None = None) -> np.ndarray:
        """Boolean mask of world points (N, 3) whose xy lie inside the footprint (and z below ``z_max``)."""
        local = apply(invert(self.pose), points)
        half_x, half_y = 0.5 * self.size[0], 0.5 * self.size[1]
        inside = (np.abs(local[:, 0]) <= half_x) & (np.abs(local[:, 1]) <= half_y)
        if z_max is not None:
            inside &= np.asarray(points, dtype=np.float64).reshape(-1, 3)[:, 2] <= z_max
        return np.asarray(inside, dtype=bool)

    def corners(self) -> np.ndarray:
        """The footprint's four corners (4, 2) in world xy, counter-clockwise."""
        hx, hy = 0.5 * self.size[0], 0.5 * self.size[1]
        local = np.array([[-hx, -hy, 0.0], [hx, -hy, 0.0], [hx, hy, 0.0], [-hx, hy, 0.0]])
        return apply(self.pose, local)[:, :2]


def disc_polygon(x: float, y: float, radius: float, sides: int = 24) -> np.ndarray:
    """A regular polygon (sides, 2) approximating a disc in world xy."""
    angles = np.linspace(0.0, 2 * math.pi, sides, endpoint=False)
    return np.stack([x + radius * np.cos(angles), y + radius * np.sin(angles)], axis=1)
