"""One pass of an open_clip ViT image tower giving both CLIP's pooled embedding and MaskCLIP's dense map.

Every block but the last runs once; the last block then runs twice from the same tokens: with
attention (the class token, as CLIP pools it) and along the value path only (``DenseViT``), which is
exactly the map MaskCLIP computes at test time. Training the dense map directly (the region-caption
loss) is what makes it point at objects; plain contrastive training leaves it near chance.
"""

from __future__ import annotations

from typing import NamedTuple

import open_clip
import torch
from torch import nn

from progport.backends.grounding.maskclip.dense_vit import DenseViT, split_qkv, tokens_to_map


class TowerOutput(NamedTuple):
    """(B, D) pooled image embeddings and (B, D, gh, gw) dense features, neither normalised."""

    pooled: torch.Tensor
    dense: torch.Tensor


class SharedTrunk(nn.Module):
    """The pooled and dense outputs of ``model.visual`` with the trunk computed once (weights shared).

    ``DenseViT`` copies the value and projection weights into 1x1 convolutions for inference; here the
    value path uses the live weights, so gradients reach the tower MaskCLIP will read.
    """

    def __init__(self, model: open_clip.CLIP) -> None:
        super().__init__()
        self.model = model
        self.dense = DenseViT(model.visual)  # its embed and trunk; c_v / c_l copies are not used

    def value_path(self, tokens: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
        """``DenseViT.value_path`` with the live value and projection weights (differentiable)."""
        visual = self.model.visual
        block = visual.transformer.resblocks[-1]
        v_weight, v_bias = split_qkv(block.attn).v
        x = tokens[:, 1:]
        v = torch.nn.functional.linear(block.ln_1(x), v_weight, v_bias)
        x = x + block.ls_1(block.attn.out_proj(v))
        x = x + block.ls_2(block.mlp(block.ln_2(x)))
        x = visual.ln_post(x) @ visual.proj
        return tokens_to_map(x, grid)

    def forward(self, images: torch.Tensor) -> TowerOutput:
        visual = self.model.visual
        grid = self.dense.grid(images.shape[-2], images.shape[-1])
        tokens = self.dense.before_last_block(images)
        last = visual.transformer.resblocks[-1](tokens)
        pooled = visual.ln_post(last[:, 0]) @ visual.proj
        return TowerOutput(pooled, self.value_path(tokens, grid))

