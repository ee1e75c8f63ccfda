"""What every renderer shares: the lighting, the rendered ``Frame``, the ``Renderer`` interface and its
registry, and the near-orthographic top-down camera both renderers take their body ids from.

It sits below ``progport.tasks.render`` (the ``fast`` renderer, the lookup by name) and
``progport.tasks.camera`` (the ``cliport`` renderer), so neither has to import the other's module.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from progport.core import workspace as ws
from progport.registry import Registry


@dataclass(frozen=True)
class Lighting:
    """TinyRenderer lighting shared by all cameras (light from above so top faces show their colour)."""

    direction: tuple[float, float, float] = (0.3, 0.2, 1.0)
    ambient: float = 0.65
    diffuse: float = 0.35
    specular: float = 0.0

    def kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``getCameraImage`` for this lighting."""
        return {
            "lightDirection": list(self.direction),
            "lightColor": [1.0, 1.0, 1.0],
            "lightAmbientCoeff": self.ambient,
            "lightDiffuseCoeff": self.diffuse,
            "lightSpecularCoeff": self.specular,
            "shadow": 0,
        }


@dataclass(frozen=True)
class Frame:
    """One rendered frame on the workspace grid: rgb (H, W, 3) uint8, height (H, W) float32, bodies (H, W) int32."""

    rgb: np.ndarray
    height: np.ndarray
    bodies: np.ndarray  # PyBullet body id per pixel, -1 where nothing but the table shows


class Renderer(ABC):
    """Renders a client's scene onto the workspace grid."""

    name: ClassVar[str] = ""
    needs_table_visual: ClassVar[bool] = True  # whether the table must be drawn by PyBullet

    def __init__(self, lighting: Lighting | None = None) -> None:
        self.lighting = lighting or Lighting()

    @abstractmethod
    def render(self, client: Any) -> Frame:
        """Render the current state of ``client``."""


RENDERERS: Registry[type[Renderer]] = Registry("renderer")

CAMERA_DISTANCE = 100.0  # metres above the table
NEAR_PLANE_Z = 0.30  # world height of the near plane: the arm parked above it never shows


def top_down(client: Any, lighting: Lighting, width: int = ws.WIDTH, height: int = ws.HEIGHT) -> Frame:
    """Render the near-orthographic top-down camera; rows follow +y, columns +x as in ``workspace``."""
    cx = 0.5 * (ws.X_MIN + ws.X_MAX)
    cy = 0.5 * (ws.Y_MIN + ws.Y_MAX)
    d = CAMERA_DISTANCE
    near, far = d - NEAR_PLANE_Z, d + 0.05
    # Up vector +y: image columns then grow with +x and image rows with -y (flipped below).
    view = client.computeViewMatrix([cx, cy, d], [cx, cy, 0.0], [0.0, 1.0, 0.0])
    half_x = 0.5 * (ws.X_MAX - ws.X_MIN) * near / d
    half_y = 0.5 * (ws.Y_MAX - ws.Y_MIN) * near / d
    proj = client.computeProjectionMatrix(-half_x, half_x, -half_y, half_y, near, far)
    _, _, rgba, depth, seg = client.getCameraImage(
        width, height, view, proj, renderer=client.ER_TINY_RENDERER, **lighting.kwargs()
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[::-1, :, :3]
    zbuf = np.asarray(depth, dtype=np.float64).reshape(height, width)[::-1]
    eye_z = far * near / (far - (far - near) * zbuf)
    heights = np.clip(d - eye_z, 0.0, ws.Z_MAX).astype(np.float32)
    bodies = np.asarray(seg, dtype=np.int64).reshape(height, width)[::-1]
    bodies = np.where(bodies < 0, -1, bodies & ((1 << 24) - 1)).astype(np.int32)
    return Frame(np.ascontiguousarray(rgb), np.ascontiguousarray(heights), np.ascontiguousarray(bodies))
