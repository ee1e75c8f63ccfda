"""Prompt-template sets and the prompt-ensembled text embedding of a concept (MaskCLIP, CLIP).

Each template is filled with the concept, encoded and L2-normalised; the embeddings are averaged and
normalised again (exactly what open_clip's zero-shot classifier builder does).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Final

from progport.backends.text.concepts import concept_phrase
from progport.registry import Registry

if TYPE_CHECKING:
    import torch

# CLIP's 80 ImageNet prompt templates (Radford et al. 2021), in open_clip's order.
OPENAI_IMAGENET_80: Final[tuple[str, ...]] = (
    "a bad photo of a {}.",
    "a photo of many {}.",
    "a sculpture of a {}.",
    "a photo of the hard to see {}.",
    "a low resolution photo of the {}.",
    "a rendering of a {}.",
    "graffiti of a {}.",
    "a bad photo of the {}.",
    "a cropped photo of the {}.",
    "a tattoo of a {}.",
    "the embroidered {}.",
    "a photo of a hard to see {}.",
    "a bright photo of a {}.",
    "a photo of a clean {}.",
    "a photo of a dirty {}.",
    "a dark photo of the {}.",
    "a drawing of a {}.",
    "a photo of my {}.",
    "the plastic {}.",
    "a photo of the cool {}.",
    "a close-up photo of a {}.",
    "a black and white photo of the {}.",
    "a painting of the {}.",
    "a painting of a {}.",
    "a pixelated photo of the {}.",
    "a sculpture of the {}.",
    "a bright photo of the {}.",
    "a cropped photo of a {}.",
    "a plastic {}.",
    "a photo of the dirty {}.",
    "a jpeg corrupted photo of a {}.",
    "a blurry photo of the {}.",
    "a photo of the {}.",
    "a good photo of the {}.",
    "a rendering of the {}.",
    "a {} in a video game.",
    "a photo of one {}.",
    "a doodle of a {}.",
    "a close-up photo of the {}.",
    "a photo of a {}.",
    "the origami {}.",
    "the {} in a video game.",
    "a sketch of a {}.",
    "a doodle of the {}.",
    "a origami {}.",
    "a low resolution photo of a {}.",
    "the toy {}.",
    "a rendition of the {}.",
    "a photo of the clean {}.",
    "a photo of a large {}.",
    "a rendition of a {}.",
    "a photo of a nice {}.",
    "a photo of a weird {}.",
    "a blurry photo of a {}.",
    "a cartoon {}.",
    "art of a {}.",
    "a sketch of the {}.",
    "a embroidered {}.",
    "a pixelated photo of a {}.",
    "itap of the {}.",
    "a jpeg corrupted photo of the {}.",
    "a good photo of a {}.",
    "a plushie {}.",
    "a photo of the nice {}.",
    "a photo of the small {}.",
    "a photo of the weird {}.",
    "the cartoon {}.",
    "art of the {}.",
    "a drawing of the {}.",
    "a photo of the large {}.",
    "a black and white photo of a {}.",
    "the plushie {}.",
    "a dark photo of a {}.",
    "itap of a {}.",
    "graffiti of the {}.",
    "a toy {}.",
    "itap of my {}.",
    "a photo of a cool {}.",
    "a photo of a small {}.",
    "a tattoo of the {}.",
)

# The five scene templates MaskCLIP adds for dense prediction.
MASKCLIP_SCENE_5: Final[tuple[str, ...]] = (
    "there is a {} in the scene.",
    "there is the {} in the scene.",
    "this is a {} in the scene.",
    "this is the {} in the scene.",
    "this is one {} in the scene.",
)

TEMPLATE_SETS: Registry[tuple[str, ...]] = Registry("prompt template set")
TEMPLATE_SETS.add("maskclip85", OPENAI_IMAGENET_80 + MASKCLIP_SCENE_5)
TEMPLATE_SETS.add("openai80", OPENAI_IMAGENET_80)
TEMPLATE_SETS.add("simple", ("a photo of a {}.",))

__all__ = ["TEMPLATE_SETS", "concept_phrase", "prompt_ensemble"]

Tokenizer = Callable[[list[str]], "torch.Tensor"]


def prompt_ensemble(
    encode_text: Callable[[torch.Tensor], torch.Tensor],
    tokenizer: Tokenizer,
    concepts: Sequence[str],
    templates: Sequence[str],
    device: torch.device | str = "cpu",
) -> torch.Tensor:
    """(N, D) unit text embeddings: per concept, the normalised mean of its normalised template embeddings."""
    import torch

    texts = [template.format(concept_phrase(c)) for c in concepts for template in templates]
    with torch.no_grad():
        tokens = tokenizer(texts).to(device)
        each = torch.nn.functional.normalize(encode_text(tokens).float(), dim=-1)
        mean = each.reshape(len(concepts), len(templates), -1).mean(dim=1)
        return torch.nn.functional.normalize(mean, dim=-1)
