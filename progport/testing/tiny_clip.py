"""Tiny random CLIP architectures (2 layers of width 64, CLIP's real vocabulary) for tests and smoke runs.

They build in well under a second and use the real tokenizer, so the whole MaskCLIP path (weights
file, dense features, prompts, caches) runs without pretrained weights. Scores are meaningless.
"""

from __future__ import annotations

import copy
from types import MappingProxyType
from typing import Any, Final

import open_clip
import torch

from progport.errors import UnknownNameError

_TEXT: Final[dict[str, Any]] = {
    "context_length": 77,
    "vocab_size": 49408,
    "width": 64,
    "heads": 1,
    "layers": 2,
}
_ARCHITECTURES: Final = MappingProxyType(
    {
        "vit": {
            "embed_dim": 32,
            "quick_gelu": True,
            "vision_cfg": {"image_size": 224, "patch_size": 16, "width": 64, "layers": 2, "head_width": 32},
            "text_cfg": _TEXT,
        },
        "resnet": {
            "embed_dim": 32,
            "quick_gelu": True,
            "vision_cfg": {"image_size": 224, "layers": [1, 1, 1, 1], "width": 8, "head_width": 64},
            "text_cfg": _TEXT,
        },
    }
)


def tiny_architecture(kind: str) -> dict[str, Any]:
    """A fresh open_clip CLIP config ("vit" or "resnet"), usable as ``MaskCLIPConfig.architecture``."""
    if kind not in _ARCHITECTURES:
        raise UnknownNameError(f"unknown tiny CLIP {kind!r} (valid: {', '.join(_ARCHITECTURES)})")
    return copy.deepcopy(_ARCHITECTURES[kind])


def tiny_clip(kind: str, seed: int) -> open_clip.CLIP:
    """A tiny ``open_clip.CLIP`` in eval mode whose random weights depend only on ``seed``."""
    architecture = tiny_architecture(kind)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = open_clip.CLIP(**architecture)
        with torch.no_grad():
            for name, parameter in model.named_parameters():
                if name.endswith("bn3.weight"):  # open_clip zero-inits these: make every block matter
                    parameter.uniform_(0.5, 1.5)
    return model.eval()
