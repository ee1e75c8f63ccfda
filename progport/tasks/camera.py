"""The CLIPort-faithful renderer: three RealSense-D415-like 480x640 views fused into the heightmap.

Camera poses and intrinsics follow CLIPort (fx = fy = 450, cx = 320, cy = 240; front, left and right
cameras 0.75 m high). Each depth image is back-projected, points inside the workspace are splatted
on the 3.125 mm grid keeping the highest, and the views are fused: colour = mean over the views
that saw the cell, height = max. Segmentation comes from the near-orthographic top-down camera, as
CLIPort takes it from its near-orthographic oracle camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from progport.core import workspace as ws
from progport.tasks.render import RENDERERS, Frame, Renderer, top_down


@dataclass(frozen=True)
class CameraConfig:
    """A pinhole camera: image size (rows, cols), focal length/centre (pixels), pose (position, euler xyz)."""

    position: tuple[float, float, float]
    euler: tuple[float, float, float]
    image_size: tuple[int, int] = (480, 640)
    focal: float = 450.0
    centre: tuple[float, float] = (320.0, 240.0)
    zrange: tuple[float, float] = (0.01, 10.0)


REALSENSE_VIEWS = (
    CameraConfig(position=(1.0, 0.0, 0.75), euler=(math.pi / 4, math.pi, -math.pi / 2)),
    CameraConfig(position=(0.0, 0.5, 0.75), euler=(math.pi / 4.5, math.pi, math.pi / 4)),
    CameraConfig(position=(0.0, -0.5, 0.75), euler=(math.pi / 4.5, math.pi, 3 * math.pi / 4)),
)


def render_view(
    client: Any, cam: CameraConfig, lighting_kwargs: dict[str, Any]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Render one camera: colour (H, W, 3) uint8, metric depth (H, W) and the camera-to-world 4x4 matrix."""
    quat = client.getQuaternionFromEuler(cam.euler)
    rot = np.asarray(client.getMatrixFromQuaternion(quat)).reshape(3, 3)
    look = np.asarray(cam.position) + rot @ np.array([0.0, 0.0, 1.0])
    up = -(rot @ np.array([0.0, 1.0, 0.0]))
    view = client.computeViewMatrix(list(cam.position), look.tolist(), up.tolist())
    rows, cols = cam.image_size
    fovh = math.degrees(2 * math.atan((rows / 2) / cam.focal))
    near, far = cam.zrange
    proj = client.computeProjectionMatrixFOV(fovh, cols / rows, near, far)
    _, _, rgba, depth, _ = client.getCameraImage(
        cols,
        rows,
        view,
        proj,
        renderer=client.ER_TINY_RENDERER,
        flags=client.ER_NO_SEGMENTATION_MASK,
        **lighting_kwargs,
    )
    color = np.asarray(rgba, dtype=np.uint8).reshape(rows, cols, 4)[..., :3]
    zbuf = np.asarray(depth, dtype=np.float64).reshape(rows, cols)
    metric = (2.0 * near * far) / (far + near - (2.0 * zbuf - 1.0) * (far - near))
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = cam.position
    return color, metric, pose


def heightmap_from_view(
    color: np.ndarray, depth: np.ndarray, pose: np.ndarray, cam: CameraConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project one view and splat it on the grid, keeping the highest point per cell."""
    rows, cols = depth.shape
    px, py = np.meshgrid(np.arange(cols, dtype=np.float64), np.arange(rows, dtype=np.float64))
    x = (px - cam.centre[0]) * depth / cam.focal
    y = (py - cam.centre[1]) * depth / cam.focal
    pts = np.stack([x, y, depth], axis=-1).reshape(-1, 3) @ pose[:3, :3].T + pose[:3, 3]
    cols_rgb = color.reshape(-1, 3)
    valid = (
        (pts[:, 0] >= ws.X_MIN)
        & (pts[:, 0] < ws.X_MAX)
        & (pts[:, 1] >= ws.Y_MIN)
        & (pts[:, 1] < ws.Y_MAX)
        & (pts[:, 2] >= ws.Z_MIN - 1e-3)  # the table top lies at z = 0 up to depth-buffer noise
        & (pts[:, 2] < ws.Z_MAX)
    )
    pts, cols_rgb = pts[valid], cols_rgb[valid]
    order = np.argsort(pts[:, 2], kind="stable")
    pts, cols_rgb = pts[order], cols_rgb[order]
    u = np.clip(np.floor((pts[:, 1] - ws.Y_MIN) / ws.PIXEL_SIZE).astype(np.int64), 0, ws.HEIGHT - 1)
    v = np.clip(np.floor((pts[:, 0] - ws.X_MIN) / ws.PIXEL_SIZE).astype(np.int64), 0, ws.WIDTH - 1)
    hmap = np.zeros((ws.HEIGHT, ws.WIDTH), dtype=np.float32)
    cmap = np.zeros((ws.HEIGHT, ws.WIDTH, 3), dtype=np.uint8)
    hmap[u, v] = np.maximum(pts[:, 2] - ws.Z_MIN, 0.0)
    cmap[u, v] = cols_rgb
    return hmap, cmap


def fuse(heightmaps: list[np.ndarray], colormaps: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """CLIPort's fusion: colour = mean over views that saw the cell, height = max over views."""
    cmaps = np.stack(colormaps).astype(np.float32)
    valid = cmaps.sum(axis=3) > 0
    repeat = valid.sum(axis=0)
    repeat[repeat == 0] = 1
    cmap = np.round(cmaps.sum(axis=0) / repeat[..., None]).astype(np.uint8)
    hmap = np.max(np.stack(heightmaps), axis=0).astype(np.float32)
    return cmap, hmap


@RENDERERS.register("cliport")
class CliportRenderer(Renderer):
    """Three 480x640 RealSense-like views fused into the heightmap; ids from the top-down camera."""

    name = "cliport"

    def render(self, client: Any) -> Frame:
        kwargs = self.lighting.kwargs()
        heights, colors = [], []
        for cam in REALSENSE_VIEWS:
            color, depth, pose = render_view(client, cam, kwargs)
            hmap, cmap = heightmap_from_view(color, depth, pose, cam)
            heights.append(hmap)
            colors.append(cmap)
        cmap, hmap = fuse(heights, colors)
        ids = top_down(client, self.lighting).bodies
        return Frame(cmap, hmap, ids)
