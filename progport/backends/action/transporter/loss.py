"""Eq. 5: cross-entropy of the expert pick pixel over all pixels and of the expert place (rotation, pixel)."""

from __future__ import annotations

from dataclasses import dataclass

import torch.nn.functional as F
from torch import Tensor


@dataclass(frozen=True)
class LossTerms:
    """The total loss and its two terms (tensors; ``total`` carries the gradient)."""

    total: Tensor
    pick: Tensor
    place: Tensor


def pick_loss(logits: Tensor, pick_pixel: Tensor) -> Tensor:
    """Mean cross-entropy of (B, H, W) logits against (B, 2) (row, col) targets."""
    b, _, w = logits.shape
    target = pick_pixel[:, 0] * w + pick_pixel[:, 1]
    return F.cross_entropy(logits.reshape(b, -1), target)


def place_loss(logits: Tensor, place_pixel: Tensor, rotation_bin: Tensor) -> Tensor:
    """Mean cross-entropy of (B, R, H, W) logits against pixel (B, 2) and rotation bin (B,) targets."""
    b, _, h, w = logits.shape
    target = (rotation_bin * h + place_pixel[:, 0]) * w + place_pixel[:, 1]
    return F.cross_entropy(logits.reshape(b, -1), target)


def transporter_loss(
    pick_logits: Tensor, place_logits: Tensor, pick_pixel: Tensor, place_pixel: Tensor, rotation_bin: Tensor
) -> LossTerms:
    """Sum of the pick and place cross-entropies."""
    pick = pick_loss(pick_logits, pick_pixel)
    place = place_loss(place_logits, place_pixel, rotation_bin)
    return LossTerms(total=pick + place, pick=pick, place=place)
