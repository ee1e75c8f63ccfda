"""Q_place: the Transporter place module with grounding fusion, batched over samples and rotations.

A key FCN runs over the whole image (gated by the place map); a query FCN runs on crops around the
pick pixel taken from n rotated copies of the image (one ``grid_sample`` for all samples and
rotations); their cross-correlation gives (B, R, H, W) logits, fused with the place map (Eq. 4).
Rotation bin r means the object turns by +2*pi*r/R (counter-clockwise about world z) from pick to place.
With ``place_gate='object'`` the output fusion gates where the picked instance's centre lands: for bin r
the place map is shifted by the offset from the pick pixel to that centre, turned by the bin's angle.
With ``place_sees_pick`` the key also gets, at every pixel, the offset to the place map's centroid and
the offset from the pick pixel (CoordConv-style), so that it can tell how far from the pick a place is.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.networks import FusedFCN, fuse_output, make_conditioning
from progport.backends.action.transporter.pick import (
    GOAL_CHANNELS,
    IN_CHANNELS,
    goal_channels,
    offset_channels,
)
from progport.registry import Registry

Correlation = Callable[[Tensor, Tensor], Tensor]
CORRELATIONS: Registry[Correlation] = Registry("cross-correlation")


@CORRELATIONS.register("conv")
def correlate_conv(key: Tensor, kernels: Tensor) -> Tensor:
    """(B, D, H, W) key x (B*R, D, C, C) kernels -> (B, R, H, W), one grouped convolution for the batch."""
    b, d, h, w = key.shape
    size = kernels.shape[-1]
    out = F.conv2d(key.reshape(1, b * d, h, w), kernels, padding=size // 2, groups=b)
    return out[0, :, :h, :w].reshape(b, -1, h, w)


@CORRELATIONS.register("fft")
def correlate_fft(key: Tensor, kernels: Tensor) -> Tensor:
    """The same correlation as ``correlate_conv`` through zero-padded real FFTs (faster on CPUs).

    Half-precision inputs (bf16/fp16 autocast) are transformed in float32: half-precision FFTs are
    unsupported for these sizes, and inexact. float32 and float64 inputs keep their precision.
    """
    b, d, h, w = key.shape
    size = kernels.shape[-1]
    shape = (h + size, w + size)  # padding large enough that the circular correlation never wraps
    key_f = torch.fft.rfft2(_at_least_float32(key), s=shape)
    ker_f = torch.fft.rfft2(_at_least_float32(kernels).reshape(b, -1, d, size, size), s=shape)
    out = torch.fft.irfft2((key_f[:, None] * ker_f.conj()).sum(dim=2), s=shape)
    half = size // 2
    return torch.roll(out, shifts=(half, half), dims=(-2, -1))[..., :h, :w]


def _at_least_float32(x: Tensor) -> Tensor:
    return x.float() if x.dtype in (torch.float16, torch.bfloat16) else x


PICK_CHANNELS = 3  # row and column offset from the pick pixel, distance to it


def pick_channels(pick_pixel: Tensor, height: int, width: int) -> Tensor:
    """(B, 2) pick pixels (row, col) -> (B, 3, H, W): each pixel's offset from the pick and its length,
    in units of the image's longer side (as ``goal_channels``)."""
    pick = pick_pixel.float()
    return offset_channels(pick[:, 0], pick[:, 1], height, width)


def rotation_angles(n_rotations: int, device: torch.device | None = None) -> Tensor:
    """Angles (radians) of the rotation bins: 2*pi*r/R for r in 0..R-1."""
    return torch.arange(n_rotations, device=device, dtype=torch.float32) * (2.0 * math.pi / n_rotations)


def crop_grid(pick_pixel: Tensor, n_rotations: int, size: int, height: int, width: int) -> Tensor:
    """``grid_sample`` grid (B, R*C, C, 2): C x C crops centred on each pick pixel, content rotated by +theta_r.

    Crop cell (i, j) has integer offset (i - C//2, j - C//2) from the pick pixel, the offsets a
    grouped convolution with padding C//2 uses, so the correlation peak lands on the place pixel.
    """
    device = pick_pixel.device
    offsets = torch.arange(size, device=device, dtype=torch.float32) - size // 2
    dy, dx = torch.meshgrid(offsets, offsets, indexing="ij")  # (C, C) row and column offsets
    theta = rotation_angles(n_rotations, device)[:, None, None]
    cos, sin = torch.cos(theta), torch.sin(theta)
    # Output offset d shows input at R(-theta) d, i.e. the content turned by +theta.
    src_x = cos * dx + sin * dy  # (R, C, C)
    src_y = -sin * dx + cos * dy
    u = pick_pixel[:, 0].float()[:, None, None, None] + src_y  # (B, R, C, C)
    v = pick_pixel[:, 1].float()[:, None, None, None] + src_x
    grid = torch.stack([(2.0 * v + 1.0) / width - 1.0, (2.0 * u + 1.0) / height - 1.0], dim=-1)
    return grid.reshape(pick_pixel.shape[0], n_rotations * size, size, 2)


def rotated_crops(stack: Tensor, pick_pixel: Tensor, n_rotations: int, size: int) -> Tensor:
    """(B, C_h, H, W) -> (B*R, C_h, C, C) rotated crops around each sample's pick pixel."""
    b, channels, height, width = stack.shape
    grid = crop_grid(pick_pixel, n_rotations, size, height, width)
    crops = F.grid_sample(stack, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    crops = crops.reshape(b, channels, n_rotations, size, size).permute(0, 2, 1, 3, 4)
    return crops.reshape(b * n_rotations, channels, size, size)


def instance_region(pick_map: Tensor, pick_pixel: Tensor, reach: int) -> Tensor:
    """(B, 1, H, W) pick maps and (B, 2) pick pixels -> (B, 1, H, W) 0/1 masks of the instance under each
    pixel: the map (> 0.5) grown from the pixel for ``reach`` steps; all 0 if the pixel is off the map."""
    mask = (pick_map > 0.5).to(pick_map.dtype)
    b = mask.shape[0]
    rows, cols = pick_pixel[:, 0].long(), pick_pixel[:, 1].long()
    region = torch.zeros_like(mask)
    index = torch.arange(b, device=mask.device)
    region[index, 0, rows, cols] = mask[index, 0, rows, cols]
    for _ in range(reach):  # a flood fill through the mask, one pixel ring per step
        region = F.max_pool2d(region, 3, stride=1, padding=1) * mask
    return region


def instance_offset(pick_map: Tensor, pick_pixel: Tensor, reach: int) -> Tensor:
    """(B, 1, H, W) pick maps and (B, 2) pick pixels -> (B, 2) (row, col) offsets to the centroid of the
    map's instance under each pixel (``instance_region``); 0 if the pixel is off the map."""
    region = instance_region(pick_map, pick_pixel, reach)
    h, w = region.shape[-2:]
    rows, cols = pick_pixel[:, 0].long(), pick_pixel[:, 1].long()
    mass = region.sum(dim=(1, 2, 3))
    grid_r = torch.arange(h, device=region.device, dtype=region.dtype)[:, None]
    grid_c = torch.arange(w, device=region.device, dtype=region.dtype)[None, :]
    centre_r = (region[:, 0] * grid_r).sum(dim=(1, 2)) / mass.clamp(min=1.0)
    centre_c = (region[:, 0] * grid_c).sum(dim=(1, 2)) / mass.clamp(min=1.0)
    offset = torch.stack([centre_r - rows.to(region.dtype), centre_c - cols.to(region.dtype)], dim=1)
    return torch.where(mass[:, None] > 0, offset, torch.zeros_like(offset))


def rotated_offsets(offset: Tensor, n_rotations: int) -> Tensor:
    """(B, 2) (row, col) offsets -> (B, R, 2): each turned by bin r's angle, as ``crop_grid`` turns content."""
    theta = rotation_angles(n_rotations, offset.device)[None].to(offset.dtype)  # (1, R)
    cos, sin = torch.cos(theta), torch.sin(theta)
    rows, cols = offset[:, 0:1], offset[:, 1:2]
    return torch.stack([sin * cols + cos * rows, cos * cols - sin * rows], dim=-1)


def shifted_gates(place_map: Tensor, offset: Tensor, n_rotations: int) -> Tensor:
    """(B, 1, H, W) place map, (B, 2) (row, col) offsets -> (B, R, H, W): bin r's gate at q is the map at
    q + R(theta_r) offset, where the instance's centre lands when the pick point goes to q."""
    b, _, h, w = place_map.shape
    turned = rotated_offsets(offset, n_rotations).reshape(b * n_rotations, 2)
    affine = torch.zeros(b * n_rotations, 2, 3, device=place_map.device, dtype=place_map.dtype)
    affine[:, 0, 0] = affine[:, 1, 1] = 1.0
    affine[:, 0, 2] = 2.0 * turned[:, 1] / w
    affine[:, 1, 2] = 2.0 * turned[:, 0] / h
    grid = F.affine_grid(affine, [b * n_rotations, 1, h, w], align_corners=False)
    maps = place_map.repeat_interleave(n_rotations, dim=0)
    gates = F.grid_sample(maps, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return gates.reshape(b, n_rotations, h, w)


class PlaceModule(nn.Module):
    """Image, pick map, place map, constants and pick pixel (B, 2) as (row, col) -> (B, R, H, W) fused logits."""

    object_gated: Tensor  # (len(actions) + 1,) bool per action embedding index, ``object_gated_ids``

    def __init__(self, config: TransporterConfig) -> None:
        super().__init__()
        self.config = config
        self.constants = make_conditioning(config)
        extra = GOAL_CHANNELS + PICK_CHANNELS if config.place_sees_pick else 0
        self.key = FusedFCN(config, IN_CHANNELS + extra, config.feature_dim, self.constants.dim)
        self.query = FusedFCN(config, IN_CHANNELS, config.feature_dim, self.constants.dim)
        self.correlate = CORRELATIONS.get(config.correlation)
        self.logit_scale = 1.0 / math.sqrt(config.feature_dim * config.crop_size**2)
        self.register_buffer("object_gated", torch.tensor(config.object_gated_ids), persistent=False)

    def forward(
        self,
        image: Tensor,
        pick_map: Tensor,
        place_map: Tensor,
        action_id: Tensor,
        relation_id: Tensor,
        pick_pixel: Tensor,
        text: Tensor | None = None,
    ) -> Tensor:
        """Fused place logits (B, R, H, W) for the given pick pixels."""
        cfg = self.config
        cond = self.constants(action_id, relation_id, text)
        key_input = image
        if cfg.place_sees_pick:
            h, w = image.shape[-2:]
            relative = pick_channels(pick_pixel, h, w).to(image.dtype)
            key_input = torch.cat([image, goal_channels(place_map), relative], dim=1)
        key = self.key(key_input, place_map, cond)
        crops = rotated_crops(torch.cat([image, pick_map], dim=1), pick_pixel, cfg.n_rotations, cfg.crop_size)
        crop_map = crops[:, IN_CHANNELS:] if cfg.fuse_query else torch.ones_like(crops[:, IN_CHANNELS:])
        kernels = self.query(crops[:, :IN_CHANNELS], crop_map, cond.repeat_interleave(cfg.n_rotations, dim=0))
        logits = self.correlate(key, kernels) * self.logit_scale
        return fuse_output(logits, self.gate(pick_map, place_map, action_id, pick_pixel), cfg.mask_floor)

    def gate(self, pick_map: Tensor, place_map: Tensor, action_id: Tensor, pick_pixel: Tensor) -> Tensor:
        """What the output fusion multiplies: the place map, or per rotation its shift (``place_gate``)."""
        if self.config.place_gate == "suction":
            return place_map
        offset = instance_offset(pick_map, pick_pixel, self.config.crop_size // 2)
        offset = offset * self.object_gated[action_id][:, None].to(offset.dtype)  # point actions: no shift
        return shifted_gates(place_map, offset, self.config.n_rotations)
