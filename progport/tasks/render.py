"""Renderers that turn the PyBullet scene into the 320x160 top-down RGB, height and body-id maps.

``fast`` (default): one near-orthographic camera 100 m above the workspace, rendered by TinyRenderer
straight to the 160x320 grid without shadows; colour, height and segmentation come from the same
render. The parallax of a 10 cm tall point at the image border is 0.5 mm, a sixth of a pixel.
``cliport`` (``progport.tasks.camera``): three RealSense-like 480x640 views fused as CLIPort does.
Both build on ``progport.tasks.frames`` (lighting, ``Frame``, ``Renderer``, the registry, the top-down camera).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from progport.tasks import camera  # noqa: F401  (registers the CLIPort renderer)
from progport.tasks.frames import (
    CAMERA_DISTANCE,
    NEAR_PLANE_Z,
    RENDERERS,
    Frame,
    Lighting,
    Renderer,
    top_down,
)
from progport.tasks.world import TABLE_RGBA

__all__ = [  # the shared pieces live in progport.tasks.frames; their old names here still work
    "CAMERA_DISTANCE",
    "NEAR_PLANE_Z",
    "RENDERERS",
    "TABLE_RGB",
    "FastRenderer",
    "Frame",
    "Lighting",
    "Renderer",
    "create_renderer",
    "renderer_class",
    "top_down",
]

TABLE_RGB = np.array([round(255 * c) for c in TABLE_RGBA[:3]], dtype=np.uint8)


@RENDERERS.register("fast")
class FastRenderer(Renderer):
    """One top-down near-orthographic TinyRenderer camera straight to 320x160 (rgb, height, ids)."""

    name = "fast"
    needs_table_visual = False  # filling the whole image with a table costs more than the objects

    def render(self, client: Any) -> Frame:
        frame = top_down(client, self.lighting)
        rgb = frame.rgb.copy()
        rgb[frame.bodies < 0] = TABLE_RGB
        return Frame(rgb, frame.height, frame.bodies)


def renderer_class(name: str) -> type[Renderer]:
    """The renderer class registered as ``name`` ("fast" or "cliport"); unknown names list the valid ones."""
    return RENDERERS.get(name)


def create_renderer(name: str) -> Renderer:
    """The renderer registered as ``name``."""
    return renderer_class(name)()
