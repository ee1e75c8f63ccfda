"""Typed configuration of the learned grounding: the network, its training run and the backend's options."""

from __future__ import annotations

import math
import warnings
from itertools import pairwise
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from progport.backends.grounding.objectness import SCENE_MAPS
from progport.backends.text.minilm import DIMENSION
from progport.core import workspace
from progport.core.limits import MAX_BATCH, MAX_ITERATIONS, MAX_SEED, check_memory
from progport.core.vocabulary import word_kinds

# Prompt templates averaged into one embedding per concept (as MaskCLIP ensembles CLIP's prompts).
TEMPLATES: tuple[str, ...] = ("{}", "a {}.", "a photo of a {}.", "there is a {} in the scene.")
# Every pooling factor (input_scale, output_scale) must divide both sides of the 320x160 heightmap.
SIDE: int = math.gcd(workspace.HEIGHT, workspace.WIDTH)
MAX_LEVELS = 8  # U-Net levels: 2**8 = 256 is more than the heightmap's shorter side
MAX_WIDTH = 1024  # channels of one level or of the stem


class NetConfig(BaseModel):
    """Widths of the RGB-D U-Net and its text-conditioned head (saved inside every checkpoint)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)  # NaN/inf: refused

    widths: tuple[int, ...] = (24, 48, 64, 96)  # encoder levels at 1/2, 1/4, 1/8, 1/16 resolution
    feature_dim: int = Field(default=32, ge=4, le=512)  # per-pixel features at 1/2 resolution
    text_dim: int = Field(default=DIMENSION, ge=1)  # the sentence encoder's output
    text_hidden: int = Field(default=128, ge=1, le=4096)
    templates: tuple[str, ...] = TEMPLATES
    height_scale: float = Field(default=10.0, gt=0, le=1000)  # metres -> network input (0.1 m -> 1.0)
    input_scale: int = Field(default=1, ge=1, le=SIDE)  # heightmap pixels per input pixel
    stem_stride: int = Field(default=2, ge=1, le=SIDE)  # a strided 3x3 stem before the U-Net (1: none)
    stem_width: int = Field(default=16, ge=1, le=MAX_WIDTH)
    # 3x3 convolutions after the stem, at its resolution: capacity where letters' strokes are still resolved
    stem_depth: int = Field(default=0, ge=0, le=16)
    # one more decoder level, at the stem's resolution (skip from the stem): masks at 1/2, not 1/4
    decode_stem: bool = False

    @property
    def output_scale(self) -> int:
        """Heightmap pixels per output pixel (the U-Net ends at half its input's resolution, or at the
        stem's with ``decode_stem``)."""
        return self.input_scale * self.stem_stride * (1 if self.decode_stem else 2)

    def training_bytes(self, batch: int, concepts: int) -> int:
        """Memory one fp32 training step of ``batch`` images x ``concepts`` words needs (weights, gradients,
        AdamW moments, activations), estimated from the settings before anything is allocated."""
        pixels = workspace.HEIGHT * workspace.WIDTH // (self.input_scale * self.stem_stride) ** 2
        levels = sum(width / 4 ** (level + 1) for level, width in enumerate(self.widths))
        image = pixels * (12 * levels + self.stem_width * (3 + 3 * self.stem_depth + 6 * self.decode_stem))
        outputs = max(workspace.HEIGHT * workspace.WIDTH // self.output_scale**2, 1)
        head = concepts * outputs * (4 * self.feature_dim + 4)  # FiLM-modulated features per concept
        weights = sum(18 * a * b + 9 * b * b for a, b in pairwise((self.stem_width, *self.widths)))
        weights += self.text_dim * self.text_hidden + self.text_hidden * 2 * self.feature_dim
        return int(4 * (batch * (image + head) + 4 * weights))

    @field_validator("widths")
    @classmethod
    def _widths(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        if not value or len(value) > MAX_LEVELS or not all(1 <= w <= MAX_WIDTH for w in value):
            raise ValueError(
                f"must be a list of 1 to {MAX_LEVELS} channel counts, each from 1 to {MAX_WIDTH}"
            )
        return value

    @field_validator("text_dim")
    @classmethod
    def _encoder_dim(cls, value: int) -> int:
        if value != DIMENSION:
            raise ValueError(f"must be {DIMENSION}, the size of the sentence encoder's embeddings")
        return value

    @field_validator("templates")
    @classmethod
    def _templates(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value or len(value) > 64:
            raise ValueError("must be a list of 1 to 64 prompt templates, each holding {} once")
        for template in value:
            try:
                filled = template.format("\0")
            except (ValueError, IndexError, KeyError):
                filled = ""
            if filled.count("\0") != 1:
                raise ValueError(f"template {template!r} must hold {{}} once (where the concept goes)")
        return value

    @model_validator(mode="after")
    def _stem_to_decode(self) -> NetConfig:
        if (self.decode_stem or self.stem_depth) and self.stem_stride == 1:
            raise ValueError("decode_stem and stem_depth need a strided stem (stem_stride > 1)")
        if SIDE % self.output_scale:
            raise ValueError(
                f"input_scale x stem_stride x {1 if self.decode_stem else 2} = {self.output_scale} must "
                f"divide {SIDE}, so that the {workspace.HEIGHT}x{workspace.WIDTH} heightmap pools evenly"
            )
        check_memory(self.training_bytes(1, 1), "this network (one image, one concept)")
        return self


class GroundingTrainConfig(BaseModel):
    """Optimisation of one grounding training run (deterministic given ``seed``).

    Named apart from the Transporter's ``TransporterTrainConfig``; the old name ``TrainConfig`` still
    imports from here, with a ``DeprecationWarning``.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)  # NaN/inf: refused

    iterations: int = Field(default=3000, ge=1, le=MAX_ITERATIONS)
    batch_size: int = Field(default=8, ge=1, le=MAX_BATCH)  # observations per step
    # present concepts first, then absent ones (the benchmark has fewer than 256 words)
    concepts_per_image: int = Field(default=8, ge=1, le=256)
    negatives: int = Field(default=2, ge=0, le=256)  # of those, how many absent train concepts at least
    # absent words drawn with weight exp(cosine of their text embedding to the anchor's / T), so a shape
    # meets other shapes and a colour other colours (0: uniform over the absent words)
    negative_temperature: float = Field(default=0.0, ge=0, le=100)
    # anchor words drawn with weight (running loss of the word)^focus, so the words the network grounds
    # worst get more of the batches (0: uniformly); ``focus_decay`` is the running mean's per-draw decay
    anchor_focus: float = Field(default=0.0, ge=0, le=10)  # higher powers overflow
    focus_decay: float = Field(default=0.9, ge=0, lt=1)
    learning_rate: float = Field(default=2e-3, gt=0, le=10)
    weight_decay: float = Field(default=1e-4, ge=0, le=10)
    dice_weight: float = Field(default=1.0, ge=0, le=1000)
    positive_weight: float = Field(default=5.0, gt=0, le=1000)  # BCE weight of object pixels (they are few)
    save_every: int = Field(default=250, ge=1, le=MAX_ITERATIONS)
    seed: int = Field(default=0, ge=0, le=MAX_SEED)


class LearnedOptions(BaseModel):
    """``checkpoint`` (file or run folder; None: the shipped model), ``device``, ``scene_map``, cache size,
    ``snap``: average each mask over the observation's RGB-D segments (``grounding.segments``),
    ``flip_average``: average the network's logits over the four flips it was trained with, and
    ``contrast``: word kinds (``color``, ``shape``; none by default) whose words are scored against
    the seen words of their kind (a softmax, not a sigmoid), so confusable shapes compete. The
    defaults are chosen on val by ``progport select`` (docs/measurements/2026-12-24-protocol.md)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    checkpoint: Path | None = None
    device: str = "cpu"
    scene_map: str = "uniform"
    image_cache_size: int = Field(default=8, ge=0, le=1024)
    snap: bool = True
    flip_average: bool = False
    contrast: tuple[str, ...] = ()

    @field_validator("contrast")
    @classmethod
    def _known_kinds(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        known = sorted(set(word_kinds().values()))
        unknown = [kind for kind in value if kind not in known]
        if unknown:
            raise ValueError(f"unknown word kind {unknown[0]!r} (known: {', '.join(known)})")
        return tuple(dict.fromkeys(value))

    @field_validator("scene_map")
    @classmethod
    def _known_map(cls, value: str) -> str:
        SCENE_MAPS.get(value)
        return value


def __getattr__(name: str) -> Any:
    """``TrainConfig``, the deprecated name of ``GroundingTrainConfig``, with a warning."""
    if name == "TrainConfig":
        warnings.warn(
            "progport.backends.grounding.learned.config.TrainConfig is deprecated: use GroundingTrainConfig",
            DeprecationWarning,
            stacklevel=2,
        )
        return GroundingTrainConfig
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
