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
from progport.backends.action.transporter.fit import FIT_SLACK_PX, fit_logits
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
    fit_margin: Tensor | None = None,
    fit_slack: float = FIT_SLACK_PX,
) -> Inference:
    """Pick = argmax of Q_pick; place = argmax over rotations x pixels of Q_place at that pick pixel.

    ``fit_margin`` (B,): for the samples where it is not NaN the place is one where the picked
    instance's footprint, grown by up to that margin, lies in the place map, whenever there is one
    (``fit_logits``, with up to ``fit_slack`` model pixels outside).
    """
    pick_logits = model.pick(image, pick_map, place_map, action_id, relation_id, text)
    pick_pixel = argmax_pixel(pick_logits)
    place_logits = model.place(image, pick_map, place_map, action_id, relation_id, pick_pixel, text)
    if fit_margin is not None and not bool(torch.isnan(fit_margin).all()):
        place_logits = fit_logits(
            place_logits, pick_map, place_map, pick_pixel, fit_margin, model.config, fit_slack
        )
    place_pixel, rotation = argmax_place(place_logits)
    return Inference(pick_logits, place_logits, pick_pixel, place_pixel, rotation)


def bin_to_yaw(rotation_bin: int, n_rotations: int) -> float:
    """Yaw (radians, in (-pi, pi]) by which the object turns for rotation bin ``rotation_bin``."""
    yaw = 2.0 * math.pi * (rotation_bin % n_rotations) / n_rotations
    return yaw - 2.0 * math.pi if yaw > math.pi else yaw


def yaw_to_bin(yaw: float, n_rotations: int) -> int:
    """Nearest rotation bin of a relative yaw (radians, any range): the dataset side of ``bin_to_yaw``."""
    return round(yaw / (2.0 * math.pi / n_rotations)) % n_rotations


def model_pixel_to_xy(pixel: tuple[float, float], config: TransporterConfig) -> tuple[float, float]:
    """World (x, y) of the centre of model pixel (row, col) (or of a fractional pixel position)."""
    full = model_to_full_pixel(pixel, config)
    x, y = workspace.pix_to_xy(full[0], full[1])
    return float(x), float(y)


def refine_place(logits: Tensor, pixel: tuple[int, int], rotation: int) -> tuple[float, float, float]:
    """Sub-pixel place and sub-bin rotation around a joint maximum of one sample's (R, H, W) place logits.

    Pixel: the probability-weighted mean of the 3 x 3 pixels around it at its rotation. Rotation: the
    vertex of the parabola through the logits of its bin and the two neighbouring bins (circular), at
    most half a bin away. Returns (row, col, rotation) as fractional model pixels and bins.
    """
    n_rot, h, w = logits.shape
    row, col = pixel
    top, left = max(row - 1, 0), max(col - 1, 0)
    window = logits[rotation, top : min(row + 2, h), left : min(col + 2, w)].double()
    weights = torch.softmax(window.flatten(), 0).reshape(window.shape)
    rows = torch.arange(top, top + window.shape[0], dtype=torch.float64, device=window.device)
    cols = torch.arange(left, left + window.shape[1], dtype=torch.float64, device=window.device)
    sub_row = float((weights.sum(1) * rows).sum())
    sub_col = float((weights.sum(0) * cols).sum())
    before, at, after = (float(logits[(rotation + k) % n_rot, row, col]) for k in (-1, 0, 1))
    curvature = before - 2.0 * at + after
    shift = 0.5 * (before - after) / curvature if curvature < 0 else 0.0
    return sub_row, sub_col, rotation + max(-0.5, min(0.5, shift))


def to_action(
    result: Inference, index: int, config: TransporterConfig, primitive: PrimitiveName, subpixel: bool = False
) -> Action:
    """Sample ``index`` of ``result`` as an Action: pose0 at yaw 0, pose1 at the relative rotation's yaw.

    ``subpixel``: the place pose and its yaw refined around the maximum (``refine_place``).
    """
    pick = result.pick_pixel[index].tolist()
    place = result.place_pixel[index].tolist()
    rotation = int(result.rotation_bin[index])
    x0, y0 = model_pixel_to_xy((pick[0], pick[1]), config)
    if not subpixel:
        x1, y1 = model_pixel_to_xy((place[0], place[1]), config)
        return Action(
            SE2Pose(x0, y0, 0.0), SE2Pose(x1, y1, bin_to_yaw(rotation, config.n_rotations)), primitive
        )
    row, col, fraction = refine_place(result.place_logits[index], (place[0], place[1]), rotation)
    x1, y1 = model_pixel_to_xy((row, col), config)  # pixel -> world is affine: fractions map exactly
    yaw = 2.0 * math.pi * fraction / config.n_rotations
    # wrapped with atan2, not bin_to_yaw's modulo: their rounding differs, and so would the episodes
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    return Action(SE2Pose(x0, y0, 0.0), SE2Pose(x1, y1, yaw), primitive)
