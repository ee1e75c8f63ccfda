"""MaskCLIP's dense ViT: CLIP's image tower whose last block keeps only the value path of attention.

Per token: v = C_v(ln_1(x)) (C_v: 1x1 conv from the value rows of ``in_proj``), x = x + out_proj(v),
x = x + mlp(ln_2(x)), then ``ln_post`` and C_l (1x1 conv from ``visual.proj``). Without softmax
attention every location keeps its own feature, aligned with CLIP's text space.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from open_clip.transformer import ResidualAttentionBlock, VisionTransformer
from torch import nn

from progport.backends.grounding.maskclip.posembed import resize_positional_embedding
from progport.errors import ConfigError


class Projection(NamedTuple):
    """One linear map y = x W^T + b."""

    weight: torch.Tensor
    bias: torch.Tensor | None


class QKV(NamedTuple):
    """The query, key and value projections packed in ``nn.MultiheadAttention.in_proj_*``."""

    q: Projection
    k: Projection
    v: Projection


def split_qkv(attn: nn.Module) -> QKV:
    """Split ``in_proj_weight`` (3C x C, rows q, k, v) and ``in_proj_bias`` into three projections.

    ``attn`` is ``nn.MultiheadAttention`` (open_clip 3) or open_clip 4's ``Attention``: both pack q, k, v.
    """
    weight: torch.Tensor | None = getattr(attn, "in_proj_weight", None)
    bias: torch.Tensor | None = getattr(attn, "in_proj_bias", None)
    if weight is None:
        raise ConfigError("MaskCLIP needs attention with a packed in_proj_weight (q, k, v of one width)")
    weights = weight.chunk(3, dim=0)
    biases: tuple[torch.Tensor | None, ...] = bias.chunk(3, dim=0) if bias is not None else (None, None, None)
    q, k, v = (Projection(w, b) for w, b in zip(weights, biases, strict=True))
    return QKV(q, k, v)


def conv1x1(weight: torch.Tensor, bias: torch.Tensor | None) -> nn.Conv2d:
    """A 1x1 convolution computing the linear map ``x W^T + b`` at every location (weights copied)."""
    out_dim, in_dim = weight.shape
    conv = nn.Conv2d(in_dim, out_dim, kernel_size=1, bias=bias is not None)
    with torch.no_grad():
        conv.weight.copy_(weight.detach().reshape(out_dim, in_dim, 1, 1))
        if bias is not None and conv.bias is not None:
            conv.bias.copy_(bias.detach())
    return conv


def tokens_to_map(tokens: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
    """(B, gh*gw, C) -> (B, C, gh, gw)."""
    return tokens.transpose(1, 2).reshape(tokens.shape[0], tokens.shape[2], grid[0], grid[1])


def map_to_tokens(feature_map: torch.Tensor) -> torch.Tensor:
    """(B, C, gh, gw) -> (B, gh*gw, C)."""
    return feature_map.flatten(2).transpose(1, 2)


class DenseViT(nn.Module):
    """(B, 3, H, W) images -> (B, D, H/p, W/p) CLIP-space features (not normalised) of an open_clip ViT."""

    def __init__(self, visual: VisionTransformer) -> None:
        super().__init__()
        if visual.attn_pool is not None or visual.proj is None:
            raise ConfigError("MaskCLIP supports CLIP ViTs with class-token pooling and a final projection")
        blocks = visual.transformer.resblocks
        if not all(isinstance(block, ResidualAttentionBlock) for block in blocks):
            raise ConfigError("MaskCLIP supports ViTs built from standard residual attention blocks")
        if not getattr(visual.transformer, "batch_first", True):  # open_clip 4 is always batch-first
            raise ConfigError("MaskCLIP expects a batch-first open_clip transformer")
        self.visual = visual
        self.patch = tuple(visual.patch_size)
        self.base_grid = tuple(visual.grid_size)
        last: ResidualAttentionBlock = blocks[-1]
        self.c_v = conv1x1(*split_qkv(last.attn).v)
        self.c_l = conv1x1(visual.proj.T, None)

    @property
    def stride(self) -> int:
        """Input pixels per output location (the patch size)."""
        return int(self.patch[0])

    def grid(self, height: int, width: int) -> tuple[int, int]:
        """Patch grid of an input size; sizes must be multiples of the patch size."""
        if height % self.patch[0] or width % self.patch[1]:
            raise ConfigError(
                f"image size {height}x{width} must be a multiple of the ViT patch size {self.patch}"
            )
        return height // self.patch[0], width // self.patch[1]

    def embed(self, images: torch.Tensor) -> torch.Tensor:
        """Patch tokens with the class token prepended, the positional table resized to the grid, ln_pre."""
        grid = self.grid(images.shape[-2], images.shape[-1])
        visual = self.visual
        x = map_to_tokens(visual.conv1(images))
        cls = visual.class_embedding.to(x.dtype).view(1, 1, -1).expand(x.shape[0], -1, -1)
        x = torch.cat([cls, x], dim=1)
        x = x + resize_positional_embedding(visual.positional_embedding, self.base_grid, grid).to(x.dtype)
        return visual.ln_pre(x)

    def before_last_block(self, images: torch.Tensor) -> torch.Tensor:
        """(B, 1 + gh*gw, C) tokens entering the last block (all earlier blocks unchanged)."""
        x = self.embed(images)
        for block in self.visual.transformer.resblocks[:-1]:
            x = block(x)
        return x

    def value_path(self, tokens: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        """The last block without attention, ln_post and C_l: (B, 1 + L, C) tokens -> (B, D, gh, gw)."""
        block: ResidualAttentionBlock = self.visual.transformer.resblocks[-1]
        x = tokens[:, 1:]
        v = map_to_tokens(self.c_v(tokens_to_map(block.ln_1(x), grid)))
        x = x + block.ls_1(block.attn.out_proj(v))
        x = x + block.ls_2(block.mlp(block.ln_2(x)))
        x = self.visual.ln_post(x)
        return self.c_l(tokens_to_map(x, grid))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        grid = self.grid(images.shape[-2], images.shape[-1])
        return self.value_path(self.before_last_block(images), grid)
