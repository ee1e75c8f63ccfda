"""The stand-in's objectives: CLIP's image-caption contrast and a region-caption contrast on the dense map.

The region term is what dense CLIP variants add: the value-path features are averaged over each
object's mask (and over the background), normalised, and scored against every distinct region caption
in the batch; the object's own caption is the target. Captions that are also true of the region (the
kind alone when its colour is named elsewhere, a synonym) are left out of its softmax rather than
pushed away, since they are not wrong.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class Regions:
    """R regions of a batch: whose image, which object id in its mask (0: background), which caption.

    ``allowed`` (R, C) is False where caption c is also true of region r but is not its target.
    """

    image: torch.Tensor  # (R,) long
    object_id: torch.Tensor  # (R,) long
    caption: torch.Tensor  # (R,) long, index into the batch's distinct region captions
    allowed: torch.Tensor  # (R, C) bool


def contrastive_loss(image: torch.Tensor, text: torch.Tensor, logit_scale: torch.Tensor) -> torch.Tensor:
    """Symmetric InfoNCE of (B, D) unit image and caption embeddings, pairs on the diagonal (CLIP's loss)."""
    logits = logit_scale * image @ text.T
    target = torch.arange(image.shape[0], device=image.device)
    return 0.5 * (F.cross_entropy(logits, target) + F.cross_entropy(logits.T, target))


def region_weights(masks: torch.Tensor, regions: Regions, grid: tuple[int, int]) -> torch.Tensor:
    """(R, gh*gw) share of each grid cell covered by each region's pixels, rows summing to 1."""
    one_hot = (masks[regions.image] == regions.object_id[:, None, None]).float()[:, None]
    cover = F.adaptive_avg_pool2d(one_hot, grid).flatten(1)
    return cover / cover.sum(dim=1, keepdim=True).clamp_min(1e-6)


def pooled_regions(dense: torch.Tensor, masks: torch.Tensor, regions: Regions) -> torch.Tensor:
    """(R, D) unit features: each region's mask-weighted mean of the (B, D, gh, gw) dense map."""
    grid = (dense.shape[-2], dense.shape[-1])
    weights = region_weights(masks, regions, grid)
    cells = dense.flatten(2)[regions.image]  # (R, D, gh*gw)
    return F.normalize(torch.einsum("rdn,rn->rd", cells, weights), dim=-1)


def region_loss(
    dense: torch.Tensor, masks: torch.Tensor, regions: Regions, captions: torch.Tensor, logit_scale: torch.Tensor
) -> torch.Tensor:
    """Cross-entropy of each region against the batch's (C, D) unit region-caption embeddings."""
    features = pooled_regions(dense, masks, regions)
    logits = (logit_scale * features @ captions.T).masked_fill(~regions.allowed, float("-inf"))
    return F.cross_entropy(logits, regions.caption)


def cell_regions(masks: torch.Tensor, regions: Regions, grid: tuple[int, int]) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, gh, gw) index of the region covering most of each grid cell (-1: none covers half of it),
    and (B, gh, gw) that share."""
    batch, objects = masks.shape[0], int(masks.max()) + 1
    lookup = torch.full((batch, objects), -1, dtype=torch.long, device=masks.device)
    lookup[regions.image, regions.object_id] = torch.arange(len(regions.image), device=masks.device)
    one_hot = F.one_hot(masks, objects).permute(0, 3, 1, 2).float()
    share, owner = F.adaptive_avg_pool2d(one_hot, grid).max(dim=1)
    index = lookup.gather(1, owner.flatten(1)).view_as(owner)
    return torch.where(share >= 0.5, index, torch.full_like(index, -1)), share


def patch_loss(
    dense: torch.Tensor, masks: torch.Tensor, regions: Regions, captions: torch.Tensor, logit_scale: torch.Tensor
) -> torch.Tensor:
    """Cross-entropy of every grid cell's own unit feature against the batch's region captions, its
    target the caption of the region covering it: MaskCLIP reads single cells, so each is trained.
    Background cells, far more numerous, weigh as much in all as the object cells."""
    grid = (dense.shape[-2], dense.shape[-1])
    index, _ = cell_regions(masks, regions, grid)
    keep = index.flatten() >= 0
    cells = F.normalize(dense.permute(0, 2, 3, 1).reshape(-1, dense.shape[1])[keep], dim=-1)
    owner = index.flatten()[keep]
    logits = (logit_scale * cells @ captions.T).masked_fill(~regions.allowed[owner], float("-inf"))
    each = F.cross_entropy(logits, regions.caption[owner], reduction="none")
    background = regions.object_id[owner] == 0
    weights = torch.where(background, 1.0 / background.sum().clamp_min(1), 1.0 / (~background).sum().clamp_min(1))
    return (each * weights).sum() / weights.sum()
