"""Validated settings of the MaskCLIP grounding backend (model, weights, prompts, sizes, caches).

Weights come from ``checkpoint`` (option ``clip_checkpoint``, CLI ``--clip-checkpoint``) or the
``PROGPORT_CLIP_CHECKPOINT`` environment variable. progport never downloads: a ``pretrained`` value
must be a local weights file too, and a tag such as ``"openai"`` is refused at once (without a network,
open_clip's download took 52 s to fail).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

from pydantic import (
    AliasChoices,
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from progport.backends.grounding.maskclip.normalise import NORMALISERS
from progport.backends.grounding.maskclip.prompts import TEMPLATE_SETS
from progport.backends.options import validation_message
from progport.errors import ConfigError

CHECKPOINT_ENV: Final = "PROGPORT_CLIP_CHECKPOINT"
VIT_B16: Final = "ViT-B-16-quickgelu"
RN50: Final = "RN50-quickgelu"
MAX_IMAGE_SIDE: Final = 2048  # pixels: CLIP's dense features of a larger image do not fit in 24 GB
_DEVICE = re.compile(r"^(cpu|auto|cuda(:\d+)?)$")


def uses_standin(clip_checkpoint: Path | None, groundings: Sequence[str], environ: Mapping[str, str]) -> bool:
    """Whether a command's CLIP is the shipped stand-in: ``--clip-checkpoint builtin`` (or its file), or
    maskclip among ``groundings`` with no weights given (flag or ``$PROGPORT_CLIP_CHECKPOINT``), where
    MaskCLIP falls back to it (docs/vl-pretraining.md), or ``$PROGPORT_CLIP_CHECKPOINT=builtin``. An
    experiment then names it, so its rows are labelled; ``run`` acts with the action model val chose for it."""
    from progport.backends.grounding.maskclip.builtin import names_standin

    if clip_checkpoint is not None:
        return names_standin(clip_checkpoint)
    env = environ.get(CHECKPOINT_ENV, "").strip()
    return names_standin(env) if env else "maskclip" in groundings


class MaskCLIPConfig(BaseModel):
    """Everything that defines a MaskCLIP grounder; bad values raise ``ConfigError`` naming the option."""

    model_config = ConfigDict(
        frozen=True, extra="forbid", populate_by_name=True, protected_namespaces=(), allow_inf_nan=False
    )

    clip_model: str = Field(VIT_B16, description=f"open_clip model name ({VIT_B16} or {RN50}).")
    architecture: dict[str, Any] | None = Field(
        None,
        description="An open_clip model config (embed_dim, vision_cfg, text_cfg, quick_gelu) to build instead.",
    )
    checkpoint: Path | None = Field(
        None,
        validation_alias=AliasChoices("checkpoint", "clip_checkpoint"),
        description=f"Local CLIP weights (.safetensors/.pt/.pth/.bin or OpenAI TorchScript); else ${CHECKPOINT_ENV}.",
    )
    pretrained: str | None = Field(
        None, description="A local weights file, as checkpoint (a download tag such as 'openai' is refused)."
    )
    device: str = Field("cpu", description="'cpu', 'cuda', 'cuda:N' or 'auto' (cuda when available).")
    templates: str = Field("maskclip85", description="Prompt template set (maskclip85, openai80, simple).")
    backgrounds: tuple[str, ...] = Field(
        ("table", "background"), description="Concepts every pixel is also scored against (softmax)."
    )
    image_size: tuple[int, int] = Field(
        (160, 320), description="(rows, cols) CLIP sees: the heightmap transposed, x down and y right."
    )
    normalisation: str = Field("softmax", description="Cosine -> [0, 1]: softmax (vs backgrounds) or minmax.")
    temperature: float | None = Field(
        None, gt=0, le=100, description="Softmax temperature; None = 1 / CLIP's logit scale."
    )
    scene_map: str = Field(
        "uniform", description="scene(): 'uniform' (the paper) or 'height' (objectness from the heightmap)."
    )
    image_cache_size: int = Field(16, ge=0, le=1024, description="Observations whose dense features are kept.")
    text_cache_size: int = Field(1024, ge=0, le=100_000, description="Concepts whose text embeddings are kept.")

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as error:
            raise ConfigError(
                validation_message(error, MaskCLIPConfig, "invalid MaskCLIP configuration")
            ) from None

    @field_validator("pretrained")
    @classmethod
    def _local_file(cls, value: str | None) -> str | None:
        from progport.backends.grounding.maskclip.builtin import is_builtin

        if value is not None and not is_builtin(value) and not Path(value).expanduser().is_file():
            raise ValueError(
                f"pretrained {value!r} is not a local file, and progport never downloads weights: pass a "
                f"local checkpoint path (--clip-checkpoint PATH or ${CHECKPOINT_ENV})"
            )
        return value

    @field_validator("templates")
    @classmethod
    def _known_templates(cls, value: str) -> str:
        TEMPLATE_SETS.get(value)
        return value

    @field_validator("scene_map")
    @classmethod
    def _known_scene_map(cls, value: str) -> str:
        from progport.backends.grounding.objectness import SCENE_MAPS

        SCENE_MAPS.get(value)
        return value

    @field_validator("normalisation")
    @classmethod
    def _known_normalisation(cls, value: str) -> str:
        NORMALISERS.get(value)
        return value

    @field_validator("device")
    @classmethod
    def _valid_device(cls, value: str) -> str:
        if not _DEVICE.match(value):
            raise ValueError(f"device {value!r} is not one of cpu, cuda, cuda:N, auto")
        return value

    @field_validator("image_size")
    @classmethod
    def _positive_size(cls, value: tuple[int, int]) -> tuple[int, int]:
        if min(value) <= 0 or max(value) > MAX_IMAGE_SIDE:
            raise ValueError(
                f"image_size {value} must be two positive integers (rows, cols) of at most {MAX_IMAGE_SIDE}"
            )
        return value

    @field_validator("backgrounds")
    @classmethod
    def _clean_backgrounds(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if any(not word.strip() for word in value):
            raise ValueError("background concepts must be non-empty words")
        return value

    @model_validator(mode="after")
    def _consistent(self) -> MaskCLIPConfig:
        if self.checkpoint is not None and self.pretrained is not None:
            raise ValueError(
                f"give either checkpoint ({self.checkpoint}) or pretrained ({self.pretrained!r}), not both"
            )
        if NORMALISERS.get(self.normalisation).uses_background and not self.backgrounds:
            raise ValueError(f"normalisation {self.normalisation!r} needs at least one background concept")
        return self
