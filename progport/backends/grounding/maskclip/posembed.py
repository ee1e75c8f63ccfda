"""Bicubic resizing of a ViT positional-embedding table to another patch grid (class row untouched).

MaskCLIP runs CLIP at the heightmap's 160x320 (a 10x20 grid) instead of 224x224 (14x14). The grid
part is interpolated bicubically with ``align_corners=False`` and, as in MaskCLIP, without antialiasing
(open_clip's checkpoint loader uses ``antialias=True``, which gives slightly different values).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

ANTIALIAS = False


def resize_positional_embedding(
    table: torch.Tensor, source_grid: tuple[int, int], target_grid: tuple[int, int]
) -> torch.Tensor:
    """(1 + gh*gw, C) table for ``target_grid`` from one laid out row-major on ``source_grid``."""
    prefix = table.shape[0] - source_grid[0] * source_grid[1]
    if prefix < 0:
        raise ValueError(f"positional table of {table.shape[0]} rows is too short for grid {source_grid}")
    if tuple(target_grid) == tuple(source_grid):
        return table
    head, grid = table[:prefix], table[prefix:]
    width = table.shape[1]
    image = grid.reshape(1, source_grid[0], source_grid[1], width).permute(0, 3, 1, 2)
    resized = F.interpolate(
        image.float(), size=tuple(target_grid), mode="bicubic", align_corners=False, antialias=ANTIALIAS
    ).to(table.dtype)
    grid_rows = resized.permute(0, 2, 3, 1).reshape(target_grid[0] * target_grid[1], width)
    return torch.cat([head, grid_rows], dim=0)
