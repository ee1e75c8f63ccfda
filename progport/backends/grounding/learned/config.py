"""Typed configuration of the learned grounding: the network and its training run."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

# Prompt templates averaged into one embedding per concept (as MaskCLIP ensembles CLIP's prompts).
TEMPLATES: tuple[str, ...] = ("{}", "a {}.", "a photo of a {}.", "there is a {} in the scene.")


class NetConfig(BaseModel):
    """Widths of the RGB-D U-Net and its text-conditioned head (saved inside every checkpoint)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    widths: tuple[int, ...] = (24, 48, 64, 96)  # encoder levels at 1/2, 1/4, 1/8, 1/16 resolution
    feature_dim: int = Field(default=32, ge=4)  # per-pixel features at 1/2 resolution
    text_dim: int = Field(default=384, ge=1)  # the sentence encoder's output
    text_hidden: int = Field(default=128, ge=1)
    templates: tuple[str, ...] = TEMPLATES
    height_scale: float = 10.0  # metres -> network input (0.1 m -> 1.0)
    input_scale: int = Field(default=1, ge=1)  # heightmap pixels per input pixel
    stem_stride: int = Field(default=2, ge=1)  # a strided 3x3 stem before the U-Net (1: none)
    stem_width: int = Field(default=16, ge=1)
    # 3x3 convolutions after the stem, at its resolution: capacity where letters' strokes are still resolved
    stem_depth: int = Field(default=0, ge=0)
    # one more decoder level, at the stem's resolution (skip from the stem): masks at 1/2, not 1/4
    decode_stem: bool = False

    @property
    def output_scale(self) -> int:
        """Heightmap pixels per output pixel (the U-Net ends at half its input's resolution, or at the
        stem's with ``decode_stem``)."""
        return self.input_scale * self.stem_stride * (1 if self.decode_stem else 2)

    @model_validator(mode="after")
    def _stem_to_decode(self) -> NetConfig:
        if (self.decode_stem or self.stem_depth) and self.stem_stride == 1:
            raise ValueError("decode_stem and stem_depth need a strided stem (stem_stride > 1)")
        return self


class TrainConfig(BaseModel):
    """Optimisation of one grounding training run (deterministic given ``seed``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    iterations: int = Field(default=3000, ge=1)
    batch_size: int = Field(default=8, ge=1)  # observations per step
    concepts_per_image: int = Field(default=8, ge=1)  # present concepts first, then absent ones
    negatives: int = Field(default=2, ge=0)  # of those, how many absent train concepts at least
    # absent words drawn with weight exp(cosine of their text embedding to the anchor's / T), so a shape
    # meets other shapes and a colour other colours (0: uniform over the absent words)
    negative_temperature: float = Field(default=0.0, ge=0)
    # anchor words drawn with weight (running loss of the word)^focus, so the words the network grounds
    # worst get more of the batches (0: uniformly); ``focus_decay`` is the running mean's per-draw decay
    anchor_focus: float = Field(default=0.0, ge=0)
    focus_decay: float = Field(default=0.9, ge=0, lt=1)
    learning_rate: float = Field(default=2e-3, gt=0)
    weight_decay: float = Field(default=1e-4, ge=0)
    dice_weight: float = Field(default=1.0, ge=0)
    positive_weight: float = Field(default=5.0, gt=0)  # BCE weight of object pixels (they are few)
    save_every: int = Field(default=250, ge=1)
    seed: int = Field(default=0, ge=0)
