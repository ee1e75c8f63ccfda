"""The CLIPort-faithful renderer: three RealSense-D415-like 480x640 views fused into the heightmap.

Camera poses and intrinsics follow CLIPort (fx = fy = 450, cx = 320, cy = 240; front, left and right
cameras 0.75 m high). Each depth image is back-projected, points inside the workspace are splatted
on the 3.125 mm grid keeping the highest, and the views are fused: colour = mean over the views
that saw the cell, height = max (``progport.core.heightmap``, the one implementation, which a real
robot's code calls too). Segmentation comes from the near-orthographic top-down camera, as
CLIPort takes it from its near-orthographic oracle camera.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from progport.core.heightmap import CameraView, Intrinsics, fuse_heightmap, splat_view
from progport.core.heightmap import fuse as fuse_splats
from progport.tasks.frames import RENDERERS, Frame, Renderer, top_down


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


def view_of(color: np.ndarray, depth: np.ndarray, pose: np.ndarray, cam: CameraConfig) -> CameraView:
    """A rendered view as the library's calibrated ``CameraView`` (fx = fy = focal, centre in pixels)."""
    return CameraView(color, depth, Intrinsics(cam.focal, cam.focal, cam.centre[0], cam.centre[1]), pose)


def heightmap_from_view(
    color: np.ndarray, depth: np.ndarray, pose: np.ndarray, cam: CameraConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Back-project one view and splat it on the grid, keeping the highest point per cell."""
    return splat_view(view_of(color, depth, pose, cam))


def fuse(heightmaps: list[np.ndarray], colormaps: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """CLIPort's fusion: colour = mean over views that saw the cell, height = max over views."""
    return fuse_splats(heightmaps, colormaps)


@RENDERERS.register("cliport")
class CliportRenderer(Renderer):
    """Three 480x640 RealSense-like views fused into the heightmap; ids from the top-down camera."""

    name = "cliport"

    def render(self, client: Any) -> Frame:
        kwargs = self.lighting.kwargs()
        views = [view_of(*render_view(client, cam, kwargs), cam) for cam in REALSENSE_VIEWS]
        cmap, hmap = fuse_heightmap(views)
        ids = top_down(client, self.lighting).bodies
        return Frame(cmap, hmap, ids)
