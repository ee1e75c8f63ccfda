"""Fully convolutional encoder-decoder with the paper's grounding fusion and FiLM conditioning.

The grounding map is resized bilinearly to every decoder layer's resolution and multiplied into its
features (Sec. 3.2, App. A.5); the output fusion of Eq. 4 multiplies the action map, taken as an
unnormalised probability map exp(logits), by the map, i.e. adds log(max(map, floor)) to the logits.
Action and relation constants are learned embeddings (slot 0 = unknown) that drive FiLM layers; a
sentence-conditioned model (the monolithic ``cliport`` baseline) feeds a frozen sentence embedding instead.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from progport.backends.action.transporter.config import TransporterConfig


def make_norm(config: TransporterConfig, channels: int) -> nn.Module:
    """GroupNorm (any batch size, deterministic) or BatchNorm, as configured."""
    if config.norm == "batch":
        return nn.BatchNorm2d(channels)
    return nn.GroupNorm(math.gcd(channels, config.norm_groups), channels)


def resize_map(grounding: Tensor, size: tuple[int, int]) -> Tensor:
    """Bilinear resize of (B, 1, H, W) maps to ``size`` (antialiased when shrinking, so thin masks survive)."""
    if tuple(grounding.shape[-2:]) == tuple(size):
        return grounding
    shrink = size[0] < grounding.shape[-2] or size[1] < grounding.shape[-1]
    return F.interpolate(grounding, size=size, mode="bilinear", align_corners=False, antialias=shrink)


def fuse_output(logits: Tensor, grounding: Tensor, floor: float) -> Tensor:
    """Eq. 4: Up(F) * exp(logits) in log space; ``grounding`` broadcasts against ``logits``."""
    return logits + torch.log(grounding.clamp(min=floor, max=1.0))


class ConstantEmbedding(nn.Module):
    """Learned embeddings of the program's action and relation constants, concatenated."""

    def __init__(self, config: TransporterConfig) -> None:
        super().__init__()
        self.action = nn.Embedding(len(config.actions) + 1, config.embed_dim)
        self.relation = nn.Embedding(len(config.relations) + 1, config.embed_dim)
        self.dim = 2 * config.embed_dim

    def forward(self, action_id: Tensor, relation_id: Tensor, text: Tensor | None = None) -> Tensor:
        """(B,) ids -> (B, 2 * embed_dim) conditioning vectors (``text`` is not read)."""
        return torch.cat([self.action(action_id), self.relation(relation_id)], dim=1)


class SentenceConditioning(nn.Module):
    """A frozen sentence embedding as the FiLM input (CLIPort's language stream; each FiLM projects it)."""

    def __init__(self, config: TransporterConfig) -> None:
        super().__init__()
        self.dim = config.sentence_dim

    def forward(self, action_id: Tensor, relation_id: Tensor, text: Tensor | None = None) -> Tensor:
        """(B, D) sentence embeddings, unchanged; the constants are not read."""
        if text is None:
            raise ValueError("a sentence-conditioned model needs the sentence embeddings (text)")
        return text


CONDITIONINGS: dict[str, type[ConstantEmbedding] | type[SentenceConditioning]] = {
    "constants": ConstantEmbedding,
    "sentence": SentenceConditioning,
    "clip-sentence": SentenceConditioning,  # the same FiLM input; the embedding comes from CLIP's text tower
}


def make_conditioning(config: TransporterConfig) -> ConstantEmbedding | SentenceConditioning:
    """The FiLM input module ``config.conditioning`` names."""
    return CONDITIONINGS[config.conditioning](config)


class FiLM(nn.Module):
    """Feature-wise affine modulation x * (1 + gamma) + beta; zero-initialised, so it starts as identity."""

    def __init__(self, cond_dim: int, channels: int) -> None:
        super().__init__()
        self.linear = nn.Linear(cond_dim, 2 * channels)
        nn.init.zeros_(self.linear.weight)
        nn.init.zeros_(self.linear.bias)

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        """Modulate (B, C, H, W) features by (B, cond_dim) conditioning."""
        gamma, beta = self.linear(cond)[:, :, None, None].chunk(2, dim=1)
        return x * (1.0 + gamma) + beta


class ResBlock(nn.Module):
    """Two 3x3 convolutions with normalisation and a (projected) identity shortcut."""

    def __init__(self, config: TransporterConfig, c_in: int, c_out: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride=stride, padding=1, bias=False)
        self.norm1 = make_norm(config, c_out)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, padding=1, bias=False)
        self.norm2 = make_norm(config, c_out)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or c_in != c_out:
            self.shortcut = nn.Sequential(
                nn.Conv2d(c_in, c_out, 1, stride=stride, bias=False), make_norm(config, c_out)
            )

    def forward(self, x: Tensor) -> Tensor:
        """relu(norm(conv(relu(norm(conv(x))))) + shortcut(x))."""
        y = F.relu(self.norm1(self.conv1(x)))
        y = self.norm2(self.conv2(y))
        return F.relu(y + self.shortcut(x))


class DecoderStage(nn.Module):
    """Upsample x2, concatenate the skip, a residual block, FiLM, then multiply by the resized map."""

    def __init__(self, config: TransporterConfig, c_in: int, c_skip: int, c_out: int, cond_dim: int) -> None:
        super().__init__()
        self.block = ResBlock(config, c_in + c_skip, c_out)
        self.film = FiLM(cond_dim, c_out)

    def forward(self, x: Tensor, skip: Tensor, cond: Tensor, grounding: Tensor) -> Tensor:
        """Decode one level up; ``grounding`` is the full-resolution (B, 1, H, W) map."""
        x = F.interpolate(x, size=skip.shape[-2:], mode="bilinear", align_corners=False)
        x = self.film(self.block(torch.cat([x, skip], dim=1)), cond)
        return x * resize_map(grounding, (x.shape[-2], x.shape[-1]))


class FusedFCN(nn.Module):
    """ResNet-style U-Net: (B, C_in, H, W) image + (B, 1, H, W) map + conditioning -> (B, C_out, H, W).

    Every decoder stage is FiLM-conditioned and gated by the grounding map at its own resolution; the
    output is raw (the caller applies the output fusion where the output is an action map).
    """

    def __init__(self, config: TransporterConfig, c_in: int, c_out: int, cond_dim: int) -> None:
        super().__init__()
        widths = config.widths
        self.mask_as_input = config.mask_as_input
        first = c_in + (1 if config.mask_as_input else 0)
        self.stem = nn.Sequential(
            nn.Conv2d(first, widths[0], 3, padding=1, bias=False), make_norm(config, widths[0]), nn.ReLU()
        )
        self.encoder = nn.ModuleList()
        for level, width in enumerate(widths):
            c_prev = widths[max(level - 1, 0)]
            blocks = [ResBlock(config, c_prev, width, stride=1 if level == 0 else 2)]
            blocks += [ResBlock(config, width, width) for _ in range(config.blocks_per_level - 1)]
            self.encoder.append(nn.Sequential(*blocks))
        self.bottleneck_film = FiLM(cond_dim, widths[-1])
        self.decoder = nn.ModuleList(
            DecoderStage(config, widths[level + 1], widths[level], widths[level], cond_dim)
            for level in reversed(range(len(widths) - 1))
        )
        self.head = nn.Conv2d(widths[0], c_out, 1)

    def forward(self, image: Tensor, grounding: Tensor, cond: Tensor) -> Tensor:
        """Raw (B, C_out, H, W) output, gated by ``grounding`` inside the decoder."""
        x = torch.cat([image, grounding], dim=1) if self.mask_as_input else image
        x = self.stem(x)
        skips = []
        for stage in self.encoder:
            x = stage(x)
            skips.append(x)
        x = self.bottleneck_film(x, cond)
        for stage, skip in zip(self.decoder, reversed(skips[:-1]), strict=True):
            x = stage(x, skip, cond, grounding)
        if len(self.decoder) == 0:  # a single level: gate the only feature map directly
            x = x * grounding
        out: Tensor = self.head(x)
        return out
