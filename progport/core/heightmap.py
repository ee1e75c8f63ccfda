"""Calibrated RGB-D cameras -> the benchmark's top-down colour map and heightmap (numpy only).

The one implementation of CLIPort's fusion: the simulator's ``cliport`` renderer calls it, and so
can a real robot's code (no simulator needed). Each view's depth image (metres along the optical
axis, as a RealSense gives it) is back-projected through its pinhole intrinsics and its
camera-to-world pose; points inside the bounds are splatted on the grid keeping the highest point
per cell; the views are fused with height = max over the views and colour = the mean colour over
the views that saw the cell. The mean (not the colour of the highest point) is CLIPort's rule, so
the maps match those the shipped models were trained on; as in CLIPort, a cell counts as seen by a
view when its splatted colour is not pure black, and a cell no view saw stays black at height 0.
Heights are z minus the bounds' z minimum (metres above the table), never below 0.

Grid: rows run along world y, columns along world x (``progport.core.workspace``); with the default
bounds and 3.125 mm pixels it is 320 x 160.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Final

import numpy as np
import numpy.typing as npt

from progport.core import workspace as ws
from progport.errors import DataError

Z_TOLERANCE: Final = 1e-3
"""Points this far below the bounds' z minimum still count (the table top, up to depth noise)."""
MAX_CELLS: Final = 4096 * 4096
"""The largest grid accepted: a pixel size in millimetres by mistake would ask for terabytes."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels: focal lengths ``fx``, ``fy`` and principal point ``cx``, ``cy``."""

    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        values = (self.fx, self.fy, self.cx, self.cy)
        if not all(np.isfinite(values)) or self.fx <= 0 or self.fy <= 0:
            raise DataError(f"intrinsics {values}: fx, fy must be positive and all four finite")

    @classmethod
    def from_matrix(cls, k: npt.ArrayLike) -> Intrinsics:
        """Intrinsics from a 3x3 camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` (skew ignored)."""
        mat = np.asarray(k, dtype=np.float64)
        if mat.shape != (3, 3):
            raise DataError(f"intrinsics matrix has shape {mat.shape}; expected 3x3")
        return cls(float(mat[0, 0]), float(mat[1, 1]), float(mat[0, 2]), float(mat[1, 2]))


@dataclass(frozen=True)
class CameraView:
    """One calibrated RGB-D image: ``rgb`` (h, w, 3) uint8, ``depth`` (h, w) metres along the optical
    axis (0, negative or non-finite: no reading), ``intrinsics`` and ``camera_to_world`` (4x4, metres;
    the camera looks along its +z with +x right and +y down in the image, OpenCV's convention)."""

    rgb: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    camera_to_world: np.ndarray

    def __post_init__(self) -> None:
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or self.rgb.dtype != np.uint8:
            raise DataError(
                f"rgb has shape {self.rgb.shape} dtype {self.rgb.dtype}; expected (h, w, 3) uint8"
            )
        if self.depth.shape != self.rgb.shape[:2] or self.depth.dtype.kind != "f":
            raise DataError(
                f"depth has shape {self.depth.shape} dtype {self.depth.dtype}; expected float metres "
                f"of the rgb's shape {self.rgb.shape[:2]}"
            )
        check_pose(np.asarray(self.camera_to_world), "camera_to_world")


def check_pose(pose: np.ndarray, where: str) -> None:
    """Refuse anything but a finite rigid 4x4 transform (rotation orthonormal within 1e-3, last row 0 0 0 1)."""
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise DataError(f"{where}: expected a finite 4x4 matrix, got shape {pose.shape}")
    if not np.allclose(pose[3], (0.0, 0.0, 0.0, 1.0)):
        raise DataError(f"{where}: the last row must be [0, 0, 0, 1], found {pose[3].tolist()}")
    rot = pose[:3, :3]
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-3) or np.linalg.det(rot) < 0:
        raise DataError(f"{where}: the upper-left 3x3 is not a rotation (orthonormal, determinant +1)")


def grid_shape(bounds: npt.ArrayLike, pixel_size: float) -> tuple[int, int]:
    """(rows along y, columns along x) of the grid over ``bounds`` [[x0, x1], [y0, y1], [z0, z1]]."""
    b = np.asarray(bounds, dtype=np.float64)
    if b.shape != (3, 2) or not np.isfinite(b).all() or not (b[:, 0] < b[:, 1]).all():
        raise DataError(f"bounds {b.tolist()}: expected [[x0, x1], [y0, y1], [z0, z1]] with each min < max")
    if not np.isfinite(pixel_size) or pixel_size <= 0:
        raise DataError(f"pixel size {pixel_size}: must be a positive number of metres")
    rows = int(np.round((b[1, 1] - b[1, 0]) / pixel_size))
    cols = int(np.round((b[0, 1] - b[0, 0]) / pixel_size))
    if rows < 1 or cols < 1 or rows * cols > MAX_CELLS:
        raise DataError(
            f"bounds and pixel size {pixel_size} give a {rows}x{cols} grid; at most {MAX_CELLS} cells"
        )
    return rows, cols


def splat_view(
    view: CameraView, bounds: npt.ArrayLike = ws.BOUNDS, pixel_size: float = ws.PIXEL_SIZE
) -> tuple[np.ndarray, np.ndarray]:
    """One view's (height (H, W) float32, colour (H, W, 3) uint8): its highest point in each cell."""
    rows_out, cols_out = grid_shape(bounds, pixel_size)
    b = np.asarray(bounds, dtype=np.float64)
    k = view.intrinsics
    depth = np.asarray(view.depth, dtype=np.float64)
    pose = np.asarray(view.camera_to_world, dtype=np.float64)
    rows, cols = depth.shape
    px, py = np.meshgrid(np.arange(cols, dtype=np.float64), np.arange(rows, dtype=np.float64))
    x = (px - k.cx) * depth / k.fx
    y = (py - k.cy) * depth / k.fy
    pts = np.stack([x, y, depth], axis=-1).reshape(-1, 3) @ pose[:3, :3].T + pose[:3, 3]
    colours = view.rgb.reshape(-1, 3)
    with np.errstate(invalid="ignore"):  # NaN depths compare False: dropped
        valid = (
            (depth.reshape(-1) > 0)
            & (pts[:, 0] >= b[0, 0])
            & (pts[:, 0] < b[0, 1])
            & (pts[:, 1] >= b[1, 0])
            & (pts[:, 1] < b[1, 1])
            & (pts[:, 2] >= b[2, 0] - Z_TOLERANCE)
            & (pts[:, 2] < b[2, 1])
        )
    pts, colours = pts[valid], colours[valid]
    order = np.argsort(pts[:, 2], kind="stable")  # written lowest first: the highest point stays
    pts, colours = pts[order], colours[order]
    u = np.clip(np.floor((pts[:, 1] - b[1, 0]) / pixel_size).astype(np.int64), 0, rows_out - 1)
    v = np.clip(np.floor((pts[:, 0] - b[0, 0]) / pixel_size).astype(np.int64), 0, cols_out - 1)
    height = np.zeros((rows_out, cols_out), dtype=np.float32)
    colour = np.zeros((rows_out, cols_out, 3), dtype=np.uint8)
    height[u, v] = np.maximum(pts[:, 2] - b[2, 0], 0.0)
    colour[u, v] = colours
    return height, colour


def fuse(heights: Sequence[np.ndarray], colours: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """CLIPort's fusion of splatted views: (colour = mean over views that saw the cell, height = max)."""
    stacked = np.stack(colours).astype(np.float32)
    seen = stacked.sum(axis=3) > 0
    repeat = seen.sum(axis=0)
    repeat[repeat == 0] = 1
    colour = np.round(stacked.sum(axis=0) / repeat[..., None]).astype(np.uint8)
    height = np.max(np.stack(heights), axis=0).astype(np.float32)
    return colour, height


def fuse_heightmap(
    views: Sequence[CameraView], bounds: npt.ArrayLike = ws.BOUNDS, pixel_size: float = ws.PIXEL_SIZE
) -> tuple[np.ndarray, np.ndarray]:
    """The fused (colour (H, W, 3) uint8, height (H, W) float32 metres above bounds' z min) of ``views``."""
    if not views:
        raise DataError("no camera views to fuse; give at least one")
    splats = [splat_view(view, bounds, pixel_size) for view in views]
    return fuse([h for h, _ in splats], [c for _, c in splats])
