"""The monolithic baseline ``cliport``: a sentence-conditioned Transporter that reads the raw instruction.

CLIPort (Shridhar et al., CoRL 2021) conditions its pick and place networks on the whole sentence;
here the same trunk as progport's ``transporter`` (same profile widths, rotations and crops) gets
the frozen all-MiniLM-L6-v2 embedding of the instruction as its FiLM input at the bottleneck and at
every decoder stage, with uniform maps (no parser, no program, no grounding). Which primitive to run
(pick-and-place or push) is that of the training task whose sentence centroid is nearest, stored in
the checkpoint (CLIPort is told each task's primitive).
Deviations from CLIPort are listed in docs/cliport.md.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final, cast, get_args

import numpy as np
import torch
from pydantic import Field

from progport.backends.action.base import ACTION, ActionRequest
from progport.backends.action.transporter.backend import TransporterAction, TransporterOptions
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.lru import LRUCache
from progport.core.records import PrimitiveName
from progport.errors import ConfigError, DataError

ENCODER_KEY: Final = "text_encoder"  # checkpoint metadata: the sentence encoder's identity
PROTOTYPES_KEY: Final = "primitive_prototypes"  # checkpoint metadata: training task -> primitive, centroid
LABEL: Final = "cliport-minilm"  # how results tables name this baseline (its language stream is MiniLM)


# what the baseline sets over a profile's model: it has no parser, program or grounding maps
BASELINE_SETTINGS: Final[dict[str, Any]] = {
    "mask_as_input": False,  # no grounding map to feed
    "pick_sees_goal": False,  # no place map to locate the goal from
    "fuse_query": False,
    "push_reach": 0.0,
    "place_sees_pick": False,  # CLIPort's key reads the image alone
    "place_gate": "suction",  # no pick mask to find the picked instance in
}


def cliport_model_config(base: TransporterConfig) -> TransporterConfig:
    """``base`` (a profile's transporter config) turned into the baseline: sentence FiLM, no grounding inputs."""
    from progport.backends.text.minilm import DIMENSION

    config: TransporterConfig = base.replace(
        conditioning="sentence", sentence_dim=DIMENSION, **BASELINE_SETTINGS
    )
    return config


def primitive_constant(primitive: str, config: TransporterConfig) -> str:
    """The action constant a sentence model's maps are built with: the push constant for a push
    (``grounding_maps`` then dilates its pick map by ``push_reach``: ``cliport-clip``), else none."""
    return config.push_actions[0] if primitive == "push" and config.push_actions else ""


def encoder_identity() -> dict[str, str]:
    """What a checkpoint records about the sentence encoder it was trained with."""
    from progport.backends.text import minilm

    return {"package": minilm.PACKAGE, "weights_sha256": minilm.WEIGHTS_SHA256}


def primitive_prototypes(
    texts: np.ndarray, primitives: Sequence[str], groups: Sequence[str]
) -> dict[str, dict[str, Any]]:
    """Per training task (``groups``): its primitive and the mean unit embedding of its instructions.

    CLIPort is told each task's primitive; the baseline instead recognises which training task an
    instruction resembles (unseen words included) and runs that task's primitive.
    """
    table: dict[str, dict[str, Any]] = {}
    for group in sorted(set(groups)):
        members = [i for i, g in enumerate(groups) if g == group]
        kinds = sorted({primitives[i] for i in members})
        if len(kinds) != 1:
            raise DataError(f"training task {group!r} mixes primitives {kinds}: one primitive per task")
        mean = texts[members].mean(axis=0)
        unit = mean / max(float(np.linalg.norm(mean)), 1e-12)
        table[group] = {"primitive": kinds[0], "embedding": [round(float(v), 6) for v in unit]}
    return table


def _checked_prototypes(metadata: Mapping[str, Any], where: Path, dim: int) -> list[tuple[str, np.ndarray]]:
    raw = metadata.get(PROTOTYPES_KEY)
    valid = set(get_args(PrimitiveName))
    problem = f"{where}: not a cliport checkpoint ({PROTOTYPES_KEY}: task -> primitive and {dim}-d embedding)"
    if not isinstance(raw, dict) or not raw:
        raise DataError(problem)
    table = []
    for entry in raw.values():
        if not isinstance(entry, dict) or entry.get("primitive") not in valid:
            raise DataError(problem)
        vector = np.asarray(entry.get("embedding"), dtype=np.float32)
        if vector.shape != (dim,) or not np.isfinite(vector).all():
            raise DataError(problem)
        table.append((str(entry["primitive"]), vector))
    return table


class CliportOptions(TransporterOptions):
    """Options of the cliport baseline: a trained run is required (``checkpoint``; nothing is shipped)."""

    sentence_cache_size: int = Field(
        default=256, ge=0, le=100_000, description="Instructions whose embedding is kept."
    )
    fit_actions: tuple[str, ...] = Field(
        default=(), description="None: the baseline has no grounding maps to fit, and CLIPort no fit."
    )


@ACTION.register("cliport")
class CliportAction(TransporterAction):
    """Pick and place (or push) from the observation and the whole instruction, CLIPort-style."""

    name = "cliport"
    label = LABEL
    Options = CliportOptions
    conditioning = "sentence"
    reads_instruction = True
    fixed_settings = ("conditioning", "sentence_dim", *BASELINE_SETTINGS)

    def __init__(self, options: CliportOptions | None = None) -> None:
        options = options or self.Options()
        if options.checkpoint is None:
            raise ConfigError(
                f"the {self.name} baseline needs a trained run (--checkpoint RUN); "
                f"train one with `progport train --action {self.name}`"
            )
        super().__init__(options)
        self.load_encoder(options)
        self.prototypes = _checked_prototypes(self.metadata, self.checkpoint, self.config.sentence_dim)
        self._sentences: LRUCache[str, np.ndarray] = LRUCache(options.sentence_cache_size)

    def load_encoder(self, options: CliportOptions) -> None:
        """Check the sentence encoder the checkpoint records against this install's, and load it."""
        from progport.backends.text.minilm import MiniLMEncoder

        recorded = self.metadata.get(ENCODER_KEY)
        if recorded != encoder_identity():
            raise DataError(
                f"{self.checkpoint}: trained with sentence encoder {recorded!r}, "
                f"but this install has {encoder_identity()!r}"
            )
        self.encoder = MiniLMEncoder.load(str(self.device))

    def encode(self, sentences: list[str]) -> np.ndarray:
        """(N, D) unit embeddings of ``sentences`` from the frozen encoder (no cache)."""
        return self.encoder.encode(sentences)

    def embed(self, instructions: Sequence[str]) -> np.ndarray:
        """(N, D) embeddings of ``instructions`` (each computed once while it stays in the cache)."""
        known: dict[str, np.ndarray] = {}
        for sentence in set(instructions):
            vector = self._sentences.get(sentence)
            if vector is not None:
                known[sentence] = vector
        missing = sorted(set(instructions) - set(known))
        if missing:
            known.update(zip(missing, self.encode(missing), strict=True))
        for sentence in missing:
            self._sentences.put(sentence, known[sentence])
        return np.stack([known[s] for s in instructions])

    def sentence_embeddings(self, requests: list[ActionRequest]) -> torch.Tensor:
        """The instructions' embeddings as the model's (B, D) FiLM input."""
        return torch.from_numpy(self.embed([r.obs.instruction for r in requests])).to(self.device)

    def primitive(self, request: ActionRequest) -> PrimitiveName:
        """The primitive of the training task whose instructions' centroid is nearest the instruction."""
        vector = self.embed([request.obs.instruction])[0]
        best = max(self.prototypes, key=lambda entry: float(entry[1] @ vector))
        return cast(PrimitiveName, best[0])  # checked against PrimitiveName on load
