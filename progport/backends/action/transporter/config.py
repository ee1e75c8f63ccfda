"""Configuration of the Transporter action networks and of their training, with named profiles.

``paper`` is the paper's setting (full 320x160 resolution, 36 rotations, 64-pixel crops, 200k AdamW
iterations at lr 2e-4) for a GPU; ``cpu-small`` halves the resolution and shrinks widths and rotations
so that a useful policy trains on two CPU cores within an hour.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from progport.core import workspace
from progport.core.limits import MAX_BATCH, MAX_ITERATIONS, MAX_SEED, check_memory
from progport.errors import ConfigError
from progport.registry import Registry

UNKNOWN = "<unk>"  # slot 0 of both constant vocabularies: a constant the model never saw


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)  # NaN/inf: refused

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "config") -> Any:
        """Validate ``data``; errors become a ``ConfigError`` naming ``source`` and each bad field."""
        try:
            return cls.model_validate(data)
        except ValidationError as err:
            raise ConfigError(f"{source}: {_describe(err)}") from None

    def replace(self, **changes: Any) -> Any:
        """A validated copy with ``changes`` applied (unknown or invalid fields raise ConfigError)."""
        return type(self).from_dict({**self.model_dump(), **changes}, source=type(self).__name__)


def _fcn_parameters(config: TransporterConfig, inputs: int) -> int:
    """Weights of one ``FusedFCN`` with ``inputs`` input channels (3x3 convolutions, shortcuts, FiLM)."""
    widths, blocks = config.widths, config.blocks_per_level
    cond = 2 * config.embed_dim if config.conditioning == "constants" else config.sentence_dim
    total = 9 * inputs * widths[0] + 2 * widths[-1] * cond
    for level, width in enumerate(widths):
        prev = widths[max(level - 1, 0)]
        total += 9 * prev * width + 9 * width * width + (prev * width if level else 0)
        total += (blocks - 1) * 18 * width * width
    for level in range(len(widths) - 1):
        wide, narrow = widths[level + 1], widths[level]
        total += 10 * (wide + narrow) * narrow + 9 * narrow * narrow + 2 * narrow * cond
    return total


def _describe(err: ValidationError) -> str:
    parts = []
    for item in err.errors():
        where = ".".join(str(p) for p in item["loc"]) or "(config)"
        parts.append(f"{where}: {item['msg']} (got {item.get('input')!r})")
    return "; ".join(parts)


# Values of fields added after the first checkpoints were written, for configs that lack them: such
# checkpoints were trained without the feature, so a missing field means "off", not the new default.
# Upper bounds of the model's sizes (docs/limits.md): beyond them a model holds no more information
# (the heightmap is 320x160; 360 bins are 1 degree apart) or cannot train in 24 GB.
MODEL_MAXIMA: dict[str, int] = {
    "height": 2 * workspace.HEIGHT, "width": 2 * workspace.WIDTH, "n_rotations": 360,
    "crop_size": 2 * workspace.HEIGHT, "blocks_per_level": 16, "feature_dim": 512, "embed_dim": 1024,
    "norm_groups": 1024, "sentence_dim": 4096,
}  # fmt: skip
MAX_LEVELS = 8  # encoder levels (len(widths)): 2**7 = 128 is already the heightmap's width
MAX_WIDTH = 2048  # channels of one level
MAX_PUSH_REACH = 1.0  # metres: the workspace is 1 m long

LEGACY_FIELDS: dict[str, Any] = {
    "push_reach": 0.0, "pick_sees_goal": False, "place_gate": "suction", "place_sees_pick": False,
}  # fmt: skip


class TransporterConfig(_Frozen):
    """Architecture of Q_pick and Q_place: resolution, rotations, crop, widths and constant vocabularies."""

    height: int = workspace.HEIGHT  # model input rows (world y); the heightmap is resized to it
    width: int = workspace.WIDTH  # model input columns (world x)
    n_rotations: int = 36  # place rotation bins over 360 degrees
    crop_size: int = 64  # query crop side at model resolution (64 px = 20 cm at full resolution)
    widths: tuple[int, ...] = (64, 128, 256, 512)  # encoder channels per level; len - 1 downsamplings
    blocks_per_level: int = 2  # residual blocks per encoder level
    feature_dim: int = 3  # channels of the key and query feature maps that are cross-correlated
    embed_dim: int = 32  # size of each learned constant embedding (FiLM input is twice this)
    norm: Literal["group", "batch"] = "group"
    norm_groups: int = 8  # GroupNorm uses gcd(channels, norm_groups) groups, so any width works
    mask_as_input: bool = True  # also feed the grounding map as an input channel (beside the fusion)
    fuse_query: bool = True  # gate the query stream with the (rotated, cropped) pick map
    mask_floor: float = 1e-4  # output fusion adds log(max(map, floor)): map 0 -> logit - 9.2
    correlation: Literal["conv", "fft"] = "conv"  # grouped-conv or FFT cross-correlation (same result)
    actions: tuple[str, ...] = ("pack", "put", "push", "move", "align", "place")
    relations: tuple[str, ...] = ("in", "into", "to", "on", "from")
    push_actions: tuple[str, ...] = ("push",)  # action constants executed as a push, not pick-and-place
    push_reach: float = 0.08  # metres: a push starts behind its object, so its pick map is dilated this far
    pick_sees_goal: bool = True  # Q_pick also gets the place map and goal-relative coordinates as inputs
    # What Q_place's output fusion gates: where the suction cup goes ("suction", Eq. 4 as in the paper),
    # or where the picked instance's centre lands ("object"): a ring is picked on its rim, so its expert
    # place lies about 3 cm outside the peg's map. Pushes and point_actions keep "suction". Chosen on
    # val at the shipped budget, model D against D' (docs/measurements/2026-12-25-training-choices.md).
    place_gate: Literal["suction", "object"] = "object"
    point_actions: tuple[str, ...] = ("align",)  # goals for the picked point itself (a rope's bead)
    # Q_place's key also gets goal-relative coordinates and the offset from the pick pixel: how far a
    # push travels (where it stops short of the zone centre) depends on both
    place_sees_pick: bool = True
    # FiLM input: the program's action/relation constants, or a frozen sentence embedding: MiniLM's
    # ("sentence", the cliport baseline) or CLIP's text tower ("clip-sentence", cliport-clip)
    conditioning: Literal["constants", "sentence", "clip-sentence"] = "constants"
    sentence_dim: int = 384  # size of the frozen sentence embedding a sentence-conditioned model reads

    @field_validator(*MODEL_MAXIMA)
    @classmethod
    def _positive(cls, value: int, info: ValidationInfo) -> int:
        if value < 1:
            raise ValueError("must be at least 1")
        top = MODEL_MAXIMA[str(info.field_name)]
        if value > top:
            raise ValueError(f"must be at most {top} (docs/limits.md)")
        return value

    @field_validator("widths")
    @classmethod
    def _widths(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        if not value or any(w < 1 for w in value):
            raise ValueError("must be a non-empty list of positive channel counts")
        if len(value) > MAX_LEVELS or max(value) > MAX_WIDTH:
            raise ValueError(f"must have at most {MAX_LEVELS} levels of at most {MAX_WIDTH} channels")
        return value

    @field_validator("mask_floor")
    @classmethod
    def _floor(cls, value: float) -> float:
        if not 0.0 < value < 1.0:
            raise ValueError("must lie strictly between 0 and 1")
        return value

    @field_validator("push_reach")
    @classmethod
    def _reach(cls, value: float) -> float:
        if not 0.0 <= value <= MAX_PUSH_REACH:
            raise ValueError(f"must lie between 0 and {MAX_PUSH_REACH} (metres, the workspace's length)")
        return value

    @field_validator("actions", "relations")
    @classmethod
    def _vocabulary(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if UNKNOWN in value or len(set(value)) != len(value):
            raise ValueError(f"must be distinct words other than {UNKNOWN!r}")
        return value

    @model_validator(mode="after")
    def _divisible(self) -> TransporterConfig:
        stride = self.stride
        for name, size in (("height", self.height), ("width", self.width), ("crop_size", self.crop_size)):
            if size % stride:
                raise ValueError(
                    f"{name}={size} must be divisible by 2**(len(widths)-1)={stride} "
                    f"(widths={list(self.widths)})"
                )
        for name in ("push_actions", "point_actions"):
            missing = [a for a in getattr(self, name) if a not in self.actions]
            if missing:
                raise ValueError(f"{name} {missing} are not in actions {list(self.actions)}")
        check_memory(self.training_bytes(1), "this model (one training sample)")
        return self

    def parameter_count(self) -> int:
        """Parameters of the three FCNs (Q_pick, Q_place's key and query), estimated from the settings."""
        extra = 4 if self.pick_sees_goal else 0
        return sum(
            _fcn_parameters(self, inputs + (1 if self.mask_as_input else 0))
            for inputs in (6 + extra, 6 + (7 if self.place_sees_pick else 0), 6)
        )

    def training_bytes(self, batch: int) -> int:
        """Memory one fp32 training step of ``batch`` samples needs (weights, gradients, AdamW moments and
        activations), estimated from the settings before anything is allocated: within about 30% of the
        measured peak for the ``paper`` and ``cpu-small`` profiles (docs/limits.md)."""
        h, w, r, c = self.height, self.width, self.n_rotations, self.crop_size
        levels = sum(width / 4**level for level, width in enumerate(self.widths))
        per_pixel = levels * (4 * self.blocks_per_level + 10)  # activations kept for the backward pass
        pixels = 2 * h * w + r * c * c  # Q_pick and the key at full size, the query on every rotated crop
        maps = r * h * w * 12  # place logits, their fusion, softmax and gradients
        if self.correlation == "fft":
            maps += r * self.feature_dim * (h + c) * (w + c) * 4
        return int(4 * (batch * (per_pixel * pixels + maps) + 4 * self.parameter_count()))

    @classmethod
    def from_saved(cls, data: dict[str, Any], source: str) -> TransporterConfig:
        """A config read back from a checkpoint or run folder (fields it predates take their legacy value)."""
        config: TransporterConfig = cls.from_dict({**LEGACY_FIELDS, **data}, source=source)
        return config

    def differing_fields(self, other: TransporterConfig) -> list[str]:
        """The fields whose values differ between this config and ``other``, in declaration order."""
        return [name for name in type(self).model_fields if getattr(self, name) != getattr(other, name)]

    @property
    def text_dim(self) -> int:
        """Width of a batch's ``text`` field: the sentence embedding's, or 0 for a constants model."""
        return 0 if self.conditioning == "constants" else self.sentence_dim

    @property
    def stride(self) -> int:
        """Total downsampling factor of the encoder."""
        return 2 ** (len(self.widths) - 1)

    @property
    def scale(self) -> tuple[float, float]:
        """Full-resolution heightmap pixels per model pixel, (rows, columns)."""
        return workspace.HEIGHT / self.height, workspace.WIDTH / self.width

    @property
    def push_reach_pixels(self) -> tuple[int, int]:
        """``push_reach`` in model pixels, (rows, columns)."""
        rows, cols = self.scale
        return round(self.push_reach / (workspace.PIXEL_SIZE * rows)), round(
            self.push_reach / (workspace.PIXEL_SIZE * cols)
        )

    @property
    def object_gated_ids(self) -> tuple[bool, ...]:
        """Per action embedding index: does ``place_gate='object'`` shift its place map (0, unknown: yes)."""
        point = set(self.push_actions) | set(self.point_actions)
        return (True, *(word not in point for word in self.actions))

    def action_id(self, word: str) -> int:
        """Embedding index of an action constant (0 = unknown)."""
        return self.actions.index(word) + 1 if word in self.actions else 0

    def relation_id(self, word: str) -> int:
        """Embedding index of a relation constant (0 = unknown)."""
        return self.relations.index(word) + 1 if word in self.relations else 0


class TransporterTrainConfig(_Frozen):
    """Imitation training: AdamW (paper lr 2e-4), batch, iterations, checkpoints and SE(2) augmentation.

    Named apart from the learned grounding's ``GroundingTrainConfig``; the old name ``TrainConfig``
    still imports from here, with a ``DeprecationWarning``.
    """

    iterations: int = Field(default=200_000, le=MAX_ITERATIONS)
    batch_size: int = Field(default=8, le=MAX_BATCH)
    lr: float = Field(default=2e-4, le=10.0)
    weight_decay: float = Field(default=0.01, ge=0.0, le=10.0)
    checkpoint_every: int = Field(default=1000, le=MAX_ITERATIONS)
    log_every: int = Field(default=10, le=MAX_ITERATIONS)
    seed: int = Field(default=0, ge=0, le=MAX_SEED)
    augment: bool = True
    # CLIPort/Ravens: rotation ~ N(0, 60 deg) about the image centre
    rotation_sigma_deg: float = Field(default=60.0, ge=0.0, le=360.0)
    # translation sigma as a fraction of the image width (~27 px)
    translation_sigma: float = Field(default=1.0 / 6.0, ge=0.0, le=1.0)
    # perturbations that move a target pixel closer than this to the border are dropped
    augment_margin: int = Field(default=2, ge=0, le=64)
    # the last ``cooldown`` iterations lower the learning rate linearly towards 0 (the decay phase of a
    # warmup-stable-decay schedule); 0 keeps it constant, as the paper does
    cooldown: int = 0

    @field_validator("iterations", "batch_size", "checkpoint_every", "log_every")
    @classmethod
    def _positive(cls, value: int) -> int:
        if value < 1:
            raise ValueError("must be at least 1")
        return value

    @field_validator("lr")
    @classmethod
    def _lr(cls, value: float) -> float:
        if not value > 0.0:
            raise ValueError("must be positive")
        return value

    @model_validator(mode="after")
    def _cooldown_fits(self) -> TransporterTrainConfig:
        if not 0 <= self.cooldown <= self.iterations:
            raise ValueError(
                f"cooldown must lie between 0 and the {self.iterations} iterations, got {self.cooldown}"
            )
        return self

    @property
    def cooldown_start(self) -> int:
        """The first iteration (0-based) whose learning rate is below ``lr``."""
        return self.iterations - self.cooldown

    def lr_at(self, iteration: int) -> float:
        """Learning rate of the step that completes iteration ``iteration + 1`` (0-based ``iteration``)."""
        if iteration < self.cooldown_start:
            return self.lr
        return self.lr * max(self.iterations - iteration, 0) / self.cooldown


@dataclass(frozen=True)
class Profile:
    """A named pair of model and training configurations."""

    name: str
    model: TransporterConfig
    train: TransporterTrainConfig


PROFILES: Registry[Profile] = Registry("transporter profile")

PROFILES.add("paper", Profile("paper", TransporterConfig(), TransporterTrainConfig()))
PROFILES.add(
    "cpu-small",
    Profile(
        "cpu-small",
        TransporterConfig(
            height=160,
            width=80,
            n_rotations=24,
            crop_size=32,
            widths=(16, 32, 64),
            blocks_per_level=1,
            embed_dim=16,
            correlation="fft",
        ),
        TransporterTrainConfig(iterations=3000, batch_size=4, checkpoint_every=250),
    ),
)


def profile(name: str) -> Profile:
    """The profile registered as ``name`` (unknown names list the valid ones)."""
    return PROFILES.get(name)


def __getattr__(name: str) -> Any:
    """``TrainConfig``, the deprecated name of ``TransporterTrainConfig``, with a warning."""
    if name == "TrainConfig":
        warnings.warn(
            "progport.backends.action.transporter.config.TrainConfig is deprecated: use TransporterTrainConfig",
            DeprecationWarning,
            stacklevel=2,
        )
        return TransporterTrainConfig
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
