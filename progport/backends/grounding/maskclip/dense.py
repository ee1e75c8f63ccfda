"""Picks the dense MaskCLIP encoder for an open_clip image tower by its type (ViT or ModifiedResNet)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from open_clip.modified_resnet import ModifiedResNet
from open_clip.transformer import VisionTransformer
from torch import nn

from progport.backends.grounding.maskclip.dense_resnet import DenseResNet
from progport.backends.grounding.maskclip.dense_vit import DenseViT
from progport.errors import ConfigError

DenseEncoder = DenseViT | DenseResNet

DENSE_ENCODERS: Final[dict[type[nn.Module], Callable[..., DenseEncoder]]] = {
    VisionTransformer: DenseViT,
    ModifiedResNet: DenseResNet,
}


def dense_encoder(visual: nn.Module) -> DenseEncoder:
    """The dense encoder wrapping ``visual`` (shares its weights; C_v and C_l are copies)."""
    for kind, build in DENSE_ENCODERS.items():
        if isinstance(visual, kind):
            return build(visual)
    supported = ", ".join(kind.__name__ for kind in DENSE_ENCODERS)
    raise ConfigError(
        f"MaskCLIP has no dense encoder for image tower {type(visual).__name__} (supported: {supported})"
    )
