"""Heightmap colour images <-> CLIP input tensors and score maps.

CLIP sees the heightmap transposed: image rows follow world x (heightmap columns) and image columns
follow world y (heightmap rows), i.e. the 320x160 heightmap becomes a 160x320 picture as seen from the
front camera (see ``progport.core.workspace``). Scores are transposed back the same way.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD

from progport.errors import DataError


def check_rgb(rgb: np.ndarray) -> np.ndarray:
    """``rgb`` itself if it is an (H, W, 3) uint8 image; a ``DataError`` saying what it is otherwise."""
    if not isinstance(rgb, np.ndarray) or rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        what = (
            f"{rgb.dtype} array of shape {rgb.shape}" if isinstance(rgb, np.ndarray) else type(rgb).__name__
        )
        raise DataError(f"MaskCLIP needs an (H, W, 3) uint8 colour heightmap, got a {what}")
    return rgb


def to_clip_input(
    rgbs: Sequence[np.ndarray],
    image_size: tuple[int, int],
    mean: Sequence[float] = OPENAI_DATASET_MEAN,
    std: Sequence[float] = OPENAI_DATASET_STD,
) -> torch.Tensor:
    """(B, 3, rows, cols) normalised CLIP input from same-shape (H, W, 3) uint8 heightmaps (transposed)."""
    batch = np.stack([check_rgb(rgb) for rgb in rgbs])
    images = torch.from_numpy(batch).permute(0, 3, 2, 1).float() / 255.0  # (B, 3, W, H): x down, y right
    if tuple(images.shape[-2:]) != tuple(image_size):
        images = F.interpolate(
            images, size=tuple(image_size), mode="bilinear", align_corners=False, antialias=True
        )
    mean_t = torch.tensor(mean, dtype=images.dtype).view(1, 3, 1, 1)
    std_t = torch.tensor(std, dtype=images.dtype).view(1, 3, 1, 1)
    return (images - mean_t) / std_t


def to_heightmap(scores: torch.Tensor, heightmap_shape: tuple[int, int]) -> torch.Tensor:
    """(B, N, h, w) score grids in CLIP image layout -> (B, N, H, W) on the heightmap, bilinearly upsampled."""
    rows, cols = heightmap_shape
    upsampled = F.interpolate(scores.float(), size=(cols, rows), mode="bilinear", align_corners=False)
    return upsampled.transpose(-1, -2)
