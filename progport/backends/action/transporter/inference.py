"""Batched two-stage inference (argmax pick, then argmax place given it) and pixels/bins -> world poses.

Model pixels are mapped to the full-resolution heightmap centre they cover, then to world (x, y) with
``progport.core.workspace.pix_to_xy``; rotation bin r becomes yaw 2*pi*r/R wrapped to (-pi, pi].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.model import TransporterNet
from progport.backends.action.transporter.preprocess import model_to_full_pixel
from progport.core import workspace
from progport.core.records import Action, PrimitiveName, SE2Pose


@dataclass(frozen=True)
class Inference:
    """Fused logits and the chosen pixels ((row, col) at model resolution) and rotation bins of a batch."""

    pick_logits: Tensor  # (B, H, W)
    place_logits: Tensor  # (B, R, H, W)
    pick_pixel: Tensor  # (B, 2)
    place_pixel: Tensor  # (B, 2)
    rotation_bin: Tensor  # (B,)


def argmax_pixel(logits: Tensor) -> Tensor:
    """(B, H, W) -> (B, 2) (row, col) of each maximum."""
    flat = logits.flatten(1).argmax(dim=1)
    w = logits.shape[-1]
    return torch.stack([flat // w, flat % w], dim=1)


def argmax_place(logits: Tensor) -> tuple[Tensor, Tensor]:
    """(B, R, H, W) -> ((B, 2) pixel, (B,) rotation bin) of the joint maximum over rotations and pixels."""
    _, _, h, w = logits.shape
    flat = logits.flatten(1).argmax(dim=1)
    rotation, rest = flat // (h * w), flat % (h * w)
    return torch.stack([rest // w, rest % w], dim=1), rotation


@torch.no_grad()
def infer(
    model: TransporterNet,
    image: Tensor,
    pick_map: Tensor,
    place_map: Tensor,
    action_id: Tensor,
    relation_id: Tensor,
    text: Tensor | None = None,
) -> Inference:
    """Pick = argmax of Q_pick; place = argmax over rotations x pixels of Q_place at that pick pixel."""
    pick_logits = model.pick(image, pick_map, place_map, action_id, relation_id, text)
    pick_pixel = argmax_pixel(pick_logits)
    place_logits = model.place(image, pick_map, place_map, action_id, relation_id, pick_pixel, text)
    place_pixel, rotation = argmax_place(place_logits)
    return Inference(pick_logits, place_logits, pick_pixel, place_pixel, rotation)


def bin_to_yaw(rotation_bin: int, n_rotations: int) -> float:
    """Yaw (radians, in (-pi, pi]) by which the object turns for rotation bin ``rotation_bin``."""
    yaw = 2.0 * math.pi * (rotation_bin % n_rotations) / n_rotations
    return yaw - 2.0 * math.pi if yaw > math.pi else yaw


def yaw_to_bin(yaw: float, n_rotations: int) -> int:
    """Nearest rotation bin of a relative yaw (radians, any range): the dataset side of ``bin_to_yaw``."""
    return round(yaw / (2.0 * math.pi / n_rotations)) % n_rotations


def model_pixel_to_xy(pixel: tuple[int, int], config: TransporterConfig) -> tuple[float, float]:
    """World (x, y) of the centre of model pixel (row, col)."""
    full = model_to_full_pixel(pixel, config)
    x, y = workspace.pix_to_xy(full[0], full[1])
    return float(x), float(y)


def to_action(result: Inference, index: int, config: TransporterConfig, primitive: PrimitiveName) -> Action:
    """Sample ``index`` of ``result`` as an Action: pose0 at yaw 0, pose1 at the relative rotation's yaw."""
    pick = result.pick_pixel[index].tolist()
    place = result.place_pixel[index].tolist()
    x0, y0 = model_pixel_to_xy((pick[0], pick[1]), config)
    x1, y1 = model_pixel_to_xy((place[0], place[1]), config)
    yaw = bin_to_yaw(int(result.rotation_bin[index]), config.n_rotations)
    return Action(SE2Pose(x0, y0, 0.0), SE2Pose(x1, y1, yaw), primitive)
