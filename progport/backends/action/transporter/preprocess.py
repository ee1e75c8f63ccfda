"""Heightmaps and grounding masks -> model tensors at model resolution, and pixel scaling both ways.

The input is CLIPort's: RGB on [0, 1] and the height repeated three times, each normalised with the
constants below. The model may run below the 320x160 heightmap resolution;
images are area-averaged and maps resized bilinearly (antialiased) to it. ``grounding_maps`` is the
one place where grounding masks become the model's pick/place maps, for training and inference alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

import numpy as np
import numpy.typing as npt
import torch
import torch.nn.functional as F
from torch import Tensor

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.networks import resize_map
from progport.core import workspace
from progport.errors import DataError

# CLIPort's input normalisation (colour on [0, 1], height in metres).
COLOR_MEAN: Final = 0.18877631
COLOR_STD: Final = 0.07276466
HEIGHT_MEAN: Final = 0.00509261
HEIGHT_STD: Final = 0.00903967


def _check(name: str, array: np.ndarray, shape: tuple[int, ...]) -> None:
    if array.shape[-len(shape) :] != shape:
        raise DataError(f"{name} has shape {array.shape}, expected (..., {', '.join(map(str, shape))})")


def heightmap_input(
    rgb: npt.NDArray[np.uint8], height: npt.NDArray[np.floating], config: TransporterConfig
) -> Tensor:
    """(B, 320, 160, 3) uint8 colour + (B, 320, 160) metres -> (B, 6, H, W) normalised float32."""
    full = (workspace.HEIGHT, workspace.WIDTH)
    _check("rgb", rgb, (*full, 3))
    _check("height", height, full)
    colour = torch.from_numpy(np.ascontiguousarray(rgb)).float().div_(255.0).permute(0, 3, 1, 2)
    colour = (colour - COLOR_MEAN) / COLOR_STD
    depth = torch.from_numpy(np.ascontiguousarray(height, dtype=np.float32))[:, None]
    depth = (depth - HEIGHT_MEAN) / HEIGHT_STD
    image = torch.cat([colour, depth.expand(-1, 3, -1, -1)], dim=1)
    if (config.height, config.width) != full:
        image = F.interpolate(image, size=(config.height, config.width), mode="area")
    return image.contiguous()


def map_input(masks: npt.NDArray[np.floating] | npt.NDArray[np.bool_], config: TransporterConfig) -> Tensor:
    """(B, 320, 160) masks in [0, 1] -> (B, 1, H, W) float32 at model resolution."""
    _check("grounding map", masks, (workspace.HEIGHT, workspace.WIDTH))
    tensor = torch.from_numpy(np.ascontiguousarray(masks, dtype=np.float32))[:, None].clamp_(0.0, 1.0)
    return resize_map(tensor, (config.height, config.width)).clamp_(0.0, 1.0).contiguous()


def dilate_maps(maps: Tensor, radius: tuple[int, int]) -> Tensor:
    """Grey dilation of (B, 1, H, W) maps by a (2 * rows + 1) x (2 * cols + 1) rectangle."""
    rows, cols = radius
    if rows == 0 and cols == 0:
        return maps
    return F.max_pool2d(maps, (2 * rows + 1, 2 * cols + 1), stride=1, padding=(rows, cols))


def grounding_maps(
    pick_masks: npt.NDArray[np.floating] | npt.NDArray[np.bool_],
    place_masks: npt.NDArray[np.floating] | npt.NDArray[np.bool_],
    action_words: Sequence[str],
    config: TransporterConfig,
) -> tuple[Tensor, Tensor]:
    """The pick and place maps the model is fused with, (B, 1, H, W) each, for training and inference alike.

    The pick map of a push action (``config.push_actions``) is dilated by ``config.push_reach``: a
    push starts behind its object, outside the object's mask, and the output fusion would otherwise
    suppress exactly the expert's start pixel.
    """
    pick = map_input(pick_masks, config)
    place = map_input(place_masks, config)
    push = torch.tensor([word in config.push_actions for word in action_words], dtype=torch.bool)
    if len(push) != len(pick):
        raise DataError(f"{len(action_words)} action words for {len(pick)} grounding maps")
    if push.any():
        pick[push] = dilate_maps(pick[push], config.push_reach_pixels)
    return pick, place


def full_to_model_pixel(pixels: npt.ArrayLike, config: TransporterConfig) -> npt.NDArray[np.int64]:
    """Full-resolution (row, col) pixels (..., 2) -> the model pixels that contain them."""
    pix = np.asarray(pixels, dtype=np.float64)
    rows, cols = config.scale
    model = np.stack([np.floor(pix[..., 0] / rows), np.floor(pix[..., 1] / cols)], axis=-1).astype(np.int64)
    return np.clip(model, 0, [config.height - 1, config.width - 1])


def model_to_full_pixel(pixels: npt.ArrayLike, config: TransporterConfig) -> npt.NDArray[np.float64]:
    """Model (row, col) pixels (..., 2) -> the (fractional) full-resolution pixel at their centres."""
    pix = np.asarray(pixels, dtype=np.float64)
    rows, cols = config.scale
    return np.stack([(pix[..., 0] + 0.5) * rows - 0.5, (pix[..., 1] + 0.5) * cols - 0.5], axis=-1)
