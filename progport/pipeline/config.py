"""One typed configuration per run: env, parser, grounding and action sections, validated once.

A ``RunConfig`` says everything a ``progport run``/``eval``/``act`` needs; backends are chosen by
name and each section's options are validated by that backend's own ``Options`` model (unknown
options are errors), so ``validate`` fails before any episode runs. ``save`` writes it as JSON next
to the outputs it produced.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError
from typing_extensions import Self

from progport.backends.options import validation_message
from progport.core.limits import MAX_EPISODES
from progport.errors import ConfigError
from progport.io.atomic import atomic_write_bytes

# How a multi-task training draws each sample's task (progport.pipeline.training.sample_bank):
# per-task uniformly, pooled every step alike, sqrt in proportion to the square root of its steps.
Sampling = Literal["per-task", "sqrt", "pooled"]

CONFIG_FILE = "run-config.json"


class Section(BaseModel):
    """Base of every section: frozen, unknown keys refused."""

    model_config = ConfigDict(frozen=True, extra="forbid", protected_namespaces=(), allow_inf_nan=False)

    @classmethod
    def build(cls, **values: Any) -> Self:
        """Construct from plain values; a bad value is a ConfigError naming its field."""
        try:
            return cls.model_validate(values)
        except ValidationError as error:
            raise ConfigError(validation_message(error, cls, f"{cls.__name__} configuration")) from None


class EnvSection(Section):
    """The benchmark task, its split and how observations are rendered."""

    task: str
    split: str | None = Field(default=None, description="None: the task's first split.")
    renderer: str = "fast"
    cache_dir: Path | None = None


class ParserSection(Section):
    """The lexicon the CCG parser reads (None: the shipped one)."""

    lexicon: Path | None = None


class BackendSection(Section):
    """A backend by registered name and its options (validated by the backend's ``Options``)."""

    name: str
    options: dict[str, Any] = Field(default_factory=dict)


class EpisodesSection(Section):
    """Which episodes: how many, and the first seed (None: the split's first seed)."""

    count: int = Field(default=10, ge=1, le=MAX_EPISODES)
    first_seed: int | None = Field(default=None, ge=0)


class RunConfig(Section):
    """The whole configuration of a run of a policy: ProgramPort, or a baseline that reads sentences.

    ``grounding`` is None exactly when the action backend reads the instruction itself (``cliport``).
    """

    env: EnvSection | None = None
    parser: ParserSection = ParserSection()
    grounding: BackendSection | None
    action: BackendSection
    episodes: EpisodesSection = EpisodesSection()

    def validate_names(self) -> None:
        """Check the task, split, renderer and backend names and options without building anything heavy."""
        if self.env is not None:
            from progport.tasks.env import EnvConfig
            from progport.tasks.render import renderer_class

            renderer_class(self.env.renderer)
            EnvConfig(task=self.env.task, split=self.env.split, renderer=self.env.renderer)
        check_grounding_section(self.action.name, self.grounding)
        check_options("grounding", self.grounding)
        check_options("action", self.action)

    def to_json(self) -> str:
        """The configuration as indented JSON (paths as strings)."""
        return json.dumps(self.model_dump(mode="json"), indent=2, sort_keys=True) + "\n"

    def save(self, folder: Path, name: str = CONFIG_FILE) -> Path:
        """Write the configuration atomically into ``folder`` (created if needed); returns the path."""
        path = folder / name
        atomic_write_bytes(path, self.to_json().encode())
        return path


def check_options(kind: str, section: BackendSection | None) -> None:
    """``section``'s options, validated by its ``kind`` (grounding or action) backend's ``Options``."""
    from progport.backends.action.base import ACTION
    from progport.backends.grounding.base import GROUNDING
    from progport.backends.options import validated_options

    if section is not None:
        registry = GROUNDING if kind == "grounding" else ACTION
        validated_options(registry.get(section.name), f"{kind} backend {section.name!r}", section.options)


def check_grounding_section(action: str, grounding: BackendSection | None) -> None:
    """A sentence-reading action backend takes no grounding; every other needs one."""
    from progport.backends.action.base import ACTION

    reads = ACTION.get(action).reads_instruction
    if reads and grounding is not None:
        raise ConfigError(
            f"--grounding does not apply to --action {action}: it reads the whole instruction "
            "(no parser, no program, no grounding)"
        )
    if not reads and grounding is None:
        raise ConfigError(f"--action {action} needs a grounding backend (--grounding)")
