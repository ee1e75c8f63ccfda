"""MaskCLIP's dense ResNet: CLIP's layer4 features through C_v and C_l, no attention pooling.

C_v is the attention pool's value projection and C_l its output projection ``c_proj``, both as 1x1
convolutions with their biases; no positional embedding is added. Works at any multiple of 32.
"""

from __future__ import annotations

import torch
from open_clip.modified_resnet import ModifiedResNet
from torch import nn

from progport.backends.grounding.maskclip.dense_vit import conv1x1
from progport.errors import ConfigError


class DenseResNet(nn.Module):
    """(B, 3, H, W) images -> (B, D, H/32, W/32) CLIP-space features (not normalised) of a ModifiedResNet."""

    stride = 32

    def __init__(self, visual: ModifiedResNet) -> None:
        super().__init__()
        self.visual = visual
        pool = visual.attnpool
        self.c_v = conv1x1(pool.v_proj.weight, pool.v_proj.bias)
        self.c_l = conv1x1(pool.c_proj.weight, pool.c_proj.bias)

    def features(self, images: torch.Tensor) -> torch.Tensor:
        """layer4 feature map (B, 32 * width, H/32, W/32)."""
        height, width = images.shape[-2:]
        if height % self.stride or width % self.stride:
            raise ConfigError(
                f"image size {height}x{width} must be a multiple of {self.stride} for a CLIP ResNet"
            )
        visual = self.visual
        x = visual.stem(images)
        return visual.layer4(visual.layer3(visual.layer2(visual.layer1(x))))

    def head(self, features: torch.Tensor) -> torch.Tensor:
        """C_l(C_v(features)): the attention pool's value path at every location."""
        return self.c_l(self.c_v(features))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(images))
