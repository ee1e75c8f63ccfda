"""Random SE(2) perturbation of whole scenes (Transporter/CLIPort augmentation), batched and seeded.

Each sample's image and grounding maps are rotated about the image centre by theta ~ N(0, sigma_rot)
and shifted by t ~ N(0, sigma_t) pixels; the expert pick and place pixels move with them. A global
rotation turns the picked object and its target alike, so the relative place rotation bin is unchanged.
Candidates that would push a target pixel off the image are redrawn (8 tries), else left unperturbed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import torch
import torch.nn.functional as F
from torch import Tensor

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterTrainConfig

TRIES = 8


@dataclass(frozen=True)
class Perturbation:
    """Per-sample rotation (radians, counter-clockwise in (col, row) = world (x, y)) and shift (d_col, d_row)."""

    theta: Tensor  # (B,)
    shift: Tensor  # (B, 2)


def _rotation(theta: Tensor) -> Tensor:
    cos, sin = torch.cos(theta), torch.sin(theta)
    return torch.stack([torch.stack([cos, -sin], -1), torch.stack([sin, cos], -1)], -2)  # (..., 2, 2)


def move_pixels(pixels: Tensor, theta: Tensor, shift: Tensor, height: int, width: int) -> Tensor:
    """Where (row, col) pixels (..., 2) land under the perturbation: p' = R(theta)(p - c) + c + t."""
    centre = torch.tensor([width / 2.0, height / 2.0], dtype=torch.float32, device=pixels.device)
    xy = torch.stack([pixels[..., 1], pixels[..., 0]], -1).float() + 0.5 - centre
    moved = (_rotation(theta) @ xy[..., None])[..., 0] + centre + shift
    return torch.stack([moved[..., 1], moved[..., 0]], -1).floor().long()


def draw_candidates(
    generator: torch.Generator, size: int, width: int, config: TransporterTrainConfig
) -> tuple[Tensor, Tensor]:
    """The candidate rotations (TRIES, B) and shifts (TRIES, B, 2) of a batch of ``size`` samples.

    Sample j's candidates are column j, so a process that trains on samples lo:hi of a global batch
    (DDP) draws the candidates of the whole batch and keeps its columns: the same numbers as one process.
    """
    theta = torch.randn(TRIES, size, generator=generator) * math.radians(config.rotation_sigma_deg)
    shift = torch.randn(TRIES, size, 2, generator=generator) * (config.translation_sigma * width)
    return theta, shift


def choose_perturbation(
    batch: TransporterBatch, theta: Tensor, shift: Tensor, config: TransporterTrainConfig
) -> Perturbation:
    """Each sample's first candidate that keeps both its target pixels ``augment_margin`` inside the image."""
    b = batch.size
    _, _, h, w = batch.image.shape
    pixels = torch.stack([batch.pick_pixel.cpu(), batch.place_pixel.cpu()], dim=1)  # (B, 2, 2)
    moved = move_pixels(pixels[None], theta[:, :, None], shift[:, :, None], h, w)  # (TRIES, B, 2, 2)
    m = config.augment_margin
    inside = (moved[..., 0] >= m) & (moved[..., 0] < h - m) & (moved[..., 1] >= m) & (moved[..., 1] < w - m)
    ok = inside.all(dim=-1)  # (TRIES, B)
    first = torch.where(ok.any(0), ok.float().argmax(0), torch.full((b,), -1))
    pick = first.clamp(min=0)
    keep = (first >= 0).float()
    rows = torch.arange(b)
    return Perturbation(theta=theta[pick, rows] * keep, shift=shift[pick, rows] * keep[:, None])


def sample_perturbation(
    batch: TransporterBatch, generator: torch.Generator, config: TransporterTrainConfig
) -> Perturbation:
    """Draw one perturbation per sample that keeps both target pixels ``augment_margin`` inside the image."""
    theta, shift = draw_candidates(generator, batch.size, int(batch.image.shape[-1]), config)
    return choose_perturbation(batch, theta, shift, config)


def warp(images: Tensor, perturbation: Perturbation, padding: str) -> Tensor:
    """Resample (B, C, H, W) so that content at p moves to R(theta)(p - c) + c + t."""
    _, _, h, w = images.shape
    theta = perturbation.theta.to(images.device)
    shift = perturbation.shift.to(images.device)
    scale = torch.tensor([w, h], dtype=torch.float32, device=images.device)
    inv = _rotation(-theta)  # (B, 2, 2)
    # In normalised coordinates: src_n = D^-1 R(-theta) D q_n - 2 D^-1 R(-theta) t, D = diag(W, H).
    linear = inv * scale[None, None, :] / scale[None, :, None]
    offset = -2.0 * (inv @ shift[..., None])[..., 0] / scale
    affine = torch.cat([linear, offset[..., None]], dim=-1)
    grid = F.affine_grid(affine, list(images.shape), align_corners=False)
    return F.grid_sample(images, grid, mode="bilinear", padding_mode=padding, align_corners=False)


def apply_perturbation(batch: TransporterBatch, perturbation: Perturbation) -> TransporterBatch:
    """``batch`` with ``perturbation`` applied to its images, maps and target pixels (on the batch's device)."""
    _, _, h, w = batch.image.shape
    device = batch.pick_pixel.device
    theta, shift = perturbation.theta.to(device), perturbation.shift.to(device)
    return replace(
        batch,
        image=warp(batch.image, perturbation, "border"),
        pick_map=warp(batch.pick_map, perturbation, "zeros"),
        place_map=warp(batch.place_map, perturbation, "zeros"),
        pick_pixel=move_pixels(batch.pick_pixel, theta, shift, h, w),
        place_pixel=move_pixels(batch.place_pixel, theta, shift, h, w),
    )


def augment(batch: TransporterBatch, generator: torch.Generator, config: TransporterTrainConfig) -> TransporterBatch:
    """A randomly SE(2)-perturbed copy of ``batch`` (``generator`` is a CPU torch.Generator)."""
    return apply_perturbation(batch, sample_perturbation(batch, generator, config))
