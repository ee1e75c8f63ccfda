"""Named open_clip architectures for the stand-in: small ViTs whose dense maps MaskCLIP can read.

A preset is an open_clip ``CLIP(**architecture)`` config, stored in the exported file's metadata, so
``--clip-checkpoint FILE`` rebuilds it without knowing the preset. Patch 8 keeps an object of the
benchmark (about 16 heightmap pixels) two patches wide; the text tower keeps CLIP's BPE vocabulary so
open_clip's own tokenizer reads it, and its width is small because the 49,408-row embedding dominates
the file (about 2 bytes per weight when exported in half precision).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from progport.registry import Registry

VOCAB_SIZE = 49408  # open_clip's SimpleTokenizer (CLIP's byte-pair vocabulary)


@dataclass(frozen=True)
class ClipPreset:
    """An architecture with a one-line description."""

    description: str
    architecture: dict[str, Any] = field(default_factory=dict)

    def build_config(self, image_size: int) -> dict[str, Any]:
        """The architecture at ``image_size`` training pixels (a copy; MaskCLIP resizes positions later)."""
        vision = {**self.architecture["vision_cfg"], "image_size": image_size}
        return {**self.architecture, "vision_cfg": vision, "text_cfg": dict(self.architecture["text_cfg"])}

    def training_bytes(self, batch_size: int, image_size: int) -> int:
        """A generous estimate of one training step's memory: weights with AdamW moments and gradients,
        and per image the activations every block keeps for the backward pass (about 12 values per token
        and channel, plus the attention maps), the text tower counted for five captions per image."""
        vision, text = self.architecture["vision_cfg"], self.architecture["text_cfg"]
        tokens = (image_size // vision["patch_size"]) ** 2 + 1
        heads = vision["width"] // vision["head_width"]
        per_image = vision["layers"] * (12 * tokens * vision["width"] + heads * tokens * tokens)
        per_image += 5 * text["layers"] * (12 * text["context_length"] * text["width"])
        weights = text["vocab_size"] * text["width"] + 12 * (
            vision["layers"] * vision["width"] ** 2 + text["layers"] * text["width"] ** 2
        )
        return 4 * (4 * weights + 2 * batch_size * per_image)


PRESETS: Registry[ClipPreset] = Registry("CLIP pretraining preset")


def _vit(width: int, layers: int, text_width: int, text_layers: int, embed: int, context: int) -> dict[str, Any]:
    return {
        "embed_dim": embed,
        "vision_cfg": {"image_size": 64, "layers": layers, "width": width, "patch_size": 8, "head_width": 64},
        "text_cfg": {"context_length": context, "vocab_size": VOCAB_SIZE, "width": text_width,
                     "heads": max(1, text_width // 64), "layers": text_layers},
        "quick_gelu": False,
    }  # fmt: skip


# 20 tokens hold every MaskCLIP prompt of every benchmark concept ("a photo of the hard to see red and
# white striped towel." is 14); longer corpus captions are cut, which only the image-level term sees.
PRESETS.add("vit-s8", ClipPreset("ViT, patch 8, width 192 x 6 layers; text width 128 x 4 (about 10M)",
                                 _vit(192, 6, 128, 4, 256, 32)))  # fmt: skip
PRESETS.add("vit-t8", ClipPreset("ViT, patch 8, width 128 x 4 layers; text width 128 x 2 (about 7.6M; CPU)",
                                 _vit(128, 4, 128, 2, 128, 20)))  # fmt: skip
PRESETS.add("vit-tiny", ClipPreset("ViT, patch 8, width 64 x 2 layers; text 64 x 1, for tests (about 3.3M)",
                                   _vit(64, 2, 64, 1, 64, 20)))  # fmt: skip
