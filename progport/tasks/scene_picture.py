"""Pictures of scenes: the heightmap transposed (x down, y right) so it looks as seen from across the table."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw


def across_table(rgb: np.ndarray, scale: int = 1) -> np.ndarray:
    """The (320, 160, 3) heightmap as a (160*scale, 320*scale, 3) picture: left = -y, bottom = front (+x)."""
    view = np.transpose(rgb, (1, 0, 2))
    return np.repeat(np.repeat(view, scale, axis=0), scale, axis=1)


def scene_picture(rgb: np.ndarray, caption: str, scale: int = 3) -> Image.Image:
    """The scene seen from across the table with ``caption`` written under it."""
    view = Image.fromarray(across_table(rgb, scale))
    band = 14 * max(1, scale // 2) + 8
    canvas = Image.new("RGB", (view.width, view.height + band), (255, 255, 255))
    canvas.paste(view, (0, 0))
    draw = ImageDraw.Draw(canvas)
    draw.text((6, view.height + 4), caption, fill=(0, 0, 0))
    return canvas
