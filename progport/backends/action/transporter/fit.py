"""Footprint fit at decoding time: keep the places where the picked instance lands wholly inside the place map.

Q_place is trained on expert places only, so nothing in its loss tells a place near a box's corner
that overhangs the rim (the object then lies on the wall and is not "in" the box) from one that fits.
The fit reads only the two grounding maps (the picked instance's footprint from the pick map, turned
by each rotation bin, correlated with the place map), so it sees what any vision-only backend sees.
A round footprint hides where its object's bounding box (what a zone metric checks) sticks out, so
the footprint is first grown by a margin (``footprint.corner_margin``: 0.41 of its radius for a
disc, none for a box, whose tight packings a margin would spoil), then by half of it, then not at
all, and the first that leaves some place is kept.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.place import correlate_fft, instance_region, rotated_crops

FIT_SLACK_PX = 0.5  # model pixels of the footprint that may fall outside the place map (edge rounding;
# chosen on val by `progport select`, docs/measurements/2026-12-24-protocol.md)
STEPS = (1.0, 0.5, 0.0)  # shares of a sample's margin tried in turn


def outside_area(region: Tensor, place_map: Tensor, pick_pixel: Tensor, config: TransporterConfig) -> Tensor:
    """(B, R, H, W) area (model pixels) of the footprint ``region`` (B, 1, H, W) outside the place map
    when the pick pixel goes to q and the object turns by bin r."""
    kernels = rotated_crops(region, pick_pixel, config.n_rotations, config.crop_size)  # (B*R, 1, C, C)
    area = kernels.sum(dim=(1, 2, 3)).reshape(region.shape[0], config.n_rotations, 1, 1)
    inside = correlate_fft(place_map.clamp(0.0, 1.0), kernels)  # beyond the image counts as outside
    return area - inside


def grown(region: Tensor, pixels: int) -> Tensor:
    """``region`` (B, 1, H, W) grown by ``pixels`` (chessboard distance)."""
    return F.max_pool2d(region, 2 * pixels + 1, stride=1, padding=pixels) if pixels > 0 else region


def fitting_places(
    pick_map: Tensor,
    place_map: Tensor,
    pick_pixel: Tensor,
    margin: Tensor,
    config: TransporterConfig,
    slack: float = FIT_SLACK_PX,
) -> Tensor:
    """(B, R, H, W) bool: places where the picked instance, grown by the largest share (``STEPS``) of its
    sample's ``margin`` (B,) (x its radius) that leaves any such place, lies inside the place map (up to
    ``slack`` model pixels outside); all False where none does, and for the samples whose margin is NaN
    (no fit asked for)."""
    region = instance_region(pick_map, pick_pixel, config.crop_size // 2)
    radius = torch.sqrt(region.sum(dim=(1, 2, 3)) / math.pi)  # (B,) of the disc of the same area
    fits = torch.zeros(
        (region.shape[0], config.n_rotations, *region.shape[-2:]), dtype=torch.bool, device=region.device
    )
    for b in range(region.shape[0]):
        if math.isnan(float(margin[b])):
            continue
        grown_by = sorted({math.ceil(step * float(margin[b] * radius[b])) for step in STEPS}, reverse=True)
        for pixels in grown_by:
            footprint = grown(region[b : b + 1], pixels)
            found = (
                outside_area(footprint, place_map[b : b + 1], pick_pixel[b : b + 1], config) <= slack
            )
            if bool(found.any()):
                fits[b] = found[0]
                break
    return fits


def fit_logits(
    logits: Tensor,
    pick_map: Tensor,
    place_map: Tensor,
    pick_pixel: Tensor,
    margin: Tensor,
    config: TransporterConfig,
    slack: float = FIT_SLACK_PX,
) -> Tensor:
    """(B, R, H, W) place logits in which, for the samples with a ``margin`` (B,) (NaN: no fit) and a
    place that fits, every place that does not is lowered below the lowest that does."""
    fits = fitting_places(pick_map, place_map, pick_pixel, margin, config, slack)
    applied = fits.flatten(1).any(dim=1)
    flat = logits.flatten(1)
    span = (flat.amax(dim=1) - flat.amin(dim=1) + 1.0)[:, None, None, None]
    lowered = torch.where(fits, logits, logits - span)
    return torch.where(applied[:, None, None, None], lowered, logits)
