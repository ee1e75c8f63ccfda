"""Ways to turn MaskCLIP cosine maps into soft masks in [0, 1] (``MaskCLIPConfig.normalisation``).

``softmax`` (the default) is a per-pixel softmax of the concept against a fixed background prompt
set at CLIP's temperature: values are probabilities on one common scale for every concept, so the
interpreter's elementwise min (``filter``) and max (``obj_union``) act as fuzzy AND / OR, and a concept
that is nowhere in the image stays low everywhere instead of being stretched up to 1. ``minmax``
stretches each map to [0, 1] on its own; it always has a pixel at 1, so it suits "where is the most X"
but not intersections of unrelated concepts.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, ClassVar

from progport.registry import Registry

if TYPE_CHECKING:
    import torch


class ScoreNormaliser(ABC):
    """Maps cosine scores (B, 1 + K, H, W) (channel 0: the concept, 1..K: backgrounds) to (B, H, W) in [0, 1]."""

    uses_background: ClassVar[bool]

    @abstractmethod
    def __call__(self, scores: torch.Tensor, logit_scale: float) -> torch.Tensor:
        """Soft mask of the concept channel."""


NORMALISERS: Registry[ScoreNormaliser] = Registry("MaskCLIP score normalisation")


class SoftmaxNormaliser(ScoreNormaliser):
    """p(concept | pixel) = softmax over (concept, backgrounds) of ``logit_scale * cosine``."""

    uses_background = True

    def __call__(self, scores: torch.Tensor, logit_scale: float) -> torch.Tensor:
        return (scores.float() * logit_scale).softmax(dim=1)[:, 0]


class MinMaxNormaliser(ScoreNormaliser):
    """(s - min) / (max - min) of the concept map, per image; a constant map gives zeros."""

    uses_background = False

    def __call__(self, scores: torch.Tensor, logit_scale: float) -> torch.Tensor:
        concept = scores[:, 0].float()
        low = concept.amin(dim=(1, 2), keepdim=True)
        span = concept.amax(dim=(1, 2), keepdim=True) - low
        return ((concept - low) / span.clamp_min(1e-12)).clamp(0.0, 1.0)


NORMALISERS.add("softmax", SoftmaxNormaliser())
NORMALISERS.add("minmax", MinMaxNormaliser())
