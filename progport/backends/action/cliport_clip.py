"""``cliport-clip``: the monolithic baseline with CLIP's towers (the paper's CLIPort row), on user CLIP weights.

The trunk, training, checkpoints and primitive choice are ``cliport``'s. Two inputs differ:

- language stream: the instruction's unit embedding from CLIP's text tower (open_clip tokenizer and
  ``encode_text``) is the FiLM input, ``sentence_dim`` = CLIP's embedding size;
- semantic stream, simplified to one channel: MaskCLIP's frozen dense image features of the colour
  heightmap dotted with that embedding give a per-pixel relevance map, normalised to [0, 1] against the
  background concepts as MaskCLIP's masks are. It is the trunk's grounding map for pick and place (input
  channel, decoder gate and output fusion), where ``cliport`` has uniform maps.

The checkpoint records the CLIP weights' SHA-256 and model name and the settings that shape the maps;
loading it with other weights is refused. Deviations from CLIPort are listed in docs/cliport.md.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Final

import numpy as np
import torch
from pydantic import Field

from progport.backends.action.base import ACTION, ActionRequest, ActionResult
from progport.backends.action.cliport import (
    ENCODER_KEY,
    CliportAction,
    CliportOptions,
    cliport_model_config,
    primitive_constant,
)
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV, MaskCLIPConfig
from progport.errors import ConfigError, DataError
from progport.io.atomic import sha256_file

if TYPE_CHECKING:
    from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder

LABEL: Final = "cliport-clip"  # how results tables name this variant
CLIP_CONFIG_KEY: Final = "clip_config"  # checkpoint metadata: the MaskCLIPConfig fields that shape the inputs
RECORDED_FIELDS: Final = (
    "clip_model",
    "architecture",
    "templates",
    "backgrounds",
    "image_size",
    "normalisation",
    "temperature",
)
TEXT_BATCH: Final = 256  # sentences per encode_text call


def cliport_clip_model_config(base: TransporterConfig, sentence_dim: int) -> TransporterConfig:
    """``cliport``'s trunk with CLIP's sentence embedding and the relevance map as its grounding map.

    Of the switches ``cliport_model_config`` turns off, ``mask_as_input`` (the map is an input channel,
    as progport's grounding maps are), ``fuse_query`` (the query crop is gated by its relevance: CLIPort's
    query network reads the crop through its language-conditioned semantic stream too) and
    ``push_reach`` (a push starts behind its object, off the relevance map, which the output fusion
    would suppress) are on again. ``pick_sees_goal`` and ``place_sees_pick`` stay off: the place map is
    the same sentence-wide map, whose centroid lies between the object and its target, not at the goal;
    so does the suction gate (a relevance map has no instance to find the picked object's centre in).
    """
    config: TransporterConfig = cliport_model_config(base).replace(
        conditioning="clip-sentence",
        sentence_dim=sentence_dim,
        mask_as_input=True,
        fuse_query=True,
        push_reach=base.push_reach,
    )
    return config


def weights_file(config: MaskCLIPConfig, environ: Mapping[str, str] | None = None) -> Path:
    """The local CLIP weights file ``config`` names (option, else ``$PROGPORT_CLIP_CHECKPOINT``).

    A pretrained tag is refused: the baseline records its weights by the file's SHA-256.
    """
    from progport.backends.grounding.maskclip.loading import resolve_weights

    env = os.environ if environ is None else environ
    if config.pretrained is not None:
        raise ConfigError(
            f"--action {LABEL} records its CLIP weights by file: give --clip-checkpoint PATH "
            f"or set {CHECKPOINT_ENV}, not pretrained={config.pretrained!r}"
        )
    if config.checkpoint is None and not env.get(CHECKPOINT_ENV, "").strip():
        raise ConfigError(
            f"--action {LABEL} needs CLIP weights: pass --clip-checkpoint PATH or set {CHECKPOINT_ENV}"
        )
    source = resolve_weights(config, env)
    path = Path(source.value).expanduser()
    if not path.is_file():
        raise DataError(f"CLIP checkpoint {path} (from {source.origin}) does not exist or is not a file")
    return path


def model_name(config: MaskCLIPConfig, path: Path) -> str:
    """The open_clip model name the weights are built as, or where their architecture comes from instead."""
    from progport.backends.grounding.maskclip.checkpoint import read_architecture
    from progport.backends.grounding.maskclip.openai_archive import is_torchscript

    if config.architecture is not None:
        return "architecture option"
    if is_torchscript(path):
        return "OpenAI TorchScript, architecture from its shapes"
    if read_architecture(path) is not None:
        return "architecture stored in the file"
    return config.clip_model


class ClipTowers:
    """CLIP's frozen towers as the baseline reads them: sentence embeddings and per-pixel relevance maps."""

    def __init__(self, grounder: MaskCLIPGrounder, identity: dict[str, str]) -> None:
        self.grounder = grounder
        self.identity = identity  # what a checkpoint records under ENCODER_KEY
        self.dim = int(self._encode_batch([""]).shape[1])

    @classmethod
    def load(
        cls,
        config: MaskCLIPConfig,
        expected: object = None,
        where: str = "",
        environ: Mapping[str, str] | None = None,
    ) -> ClipTowers:
        """Load the CLIP weights ``config`` names; with ``expected`` (a checkpoint's record), refuse other weights.

        The file is hashed before it is read, so a run trained on other weights fails in one line.
        """
        from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder

        path = weights_file(config, environ)
        identity = {
            "encoder": "open_clip",
            "clip_model": model_name(config, path),
            "weights_sha256": sha256_file(path),
        }
        if expected is not None and expected != identity:
            if not isinstance(expected, dict) or not isinstance(expected.get("weights_sha256"), str):
                raise DataError(
                    f"{where}: not a {LABEL} checkpoint ({ENCODER_KEY}: the CLIP weights' identity)"
                )
            raise DataError(
                f"{where}: trained with CLIP weights sha256 {expected['weights_sha256'][:16]} "
                f"({expected.get('clip_model')}), but {path} has sha256 {identity['weights_sha256'][:16]} "
                f"({identity['clip_model']}): give the CLIP checkpoint it was trained with "
                f"(--clip-checkpoint or ${CHECKPOINT_ENV})"
            )
        grounder = MaskCLIPGrounder.from_config(config.model_copy(update={"checkpoint": path}))
        return cls(grounder, identity)

    def recorded_config(self) -> dict[str, Any]:
        """The MaskCLIPConfig fields that shape the embeddings and maps (checkpoint ``CLIP_CONFIG_KEY``)."""
        return self.grounder.config.model_dump(mode="json", include=set(RECORDED_FIELDS))

    def encode(self, sentences: Sequence[str]) -> np.ndarray:
        """(N, D) float32 unit embeddings of whole sentences from CLIP's text tower (no prompt templates)."""
        parts = [np.zeros((0, self.dim), dtype=np.float32)]
        parts += [
            self._encode_batch(sentences[i : i + TEXT_BATCH]) for i in range(0, len(sentences), TEXT_BATCH)
        ]
        return np.concatenate(parts)

    def _encode_batch(self, sentences: Sequence[str]) -> np.ndarray:
        grounder = self.grounder
        with torch.inference_mode():
            tokens = grounder.tokenizer(list(sentences)).to(grounder.device)
            vectors = torch.nn.functional.normalize(grounder.model.encode_text(tokens).float(), dim=-1)
        return vectors.cpu().numpy().astype(np.float32)

    def relevance(self, rgbs: Sequence[np.ndarray], embeddings: np.ndarray) -> np.ndarray:
        """(B, 320, 160) float32 maps in [0, 1]: each heightmap's dense CLIP features dotted with its
        sentence's embedding (B, D), normalised as MaskCLIP's masks (dense features cached per image)."""
        return self.grounder.query_maps(rgbs, torch.from_numpy(np.ascontiguousarray(embeddings)))


class CliportClipOptions(CliportOptions):
    """Options of ``cliport-clip``: a trained run and the CLIP weights it was trained with."""

    clip_checkpoint: Path | None = Field(
        default=None, description=f"The run's CLIP weights file (else ${CHECKPOINT_ENV})."
    )
    image_cache_size: int = Field(
        default=16, ge=0, description="Observations whose dense CLIP features are kept."
    )


@ACTION.register(LABEL)
class CliportClipAction(CliportAction):
    """``cliport`` with CLIP's text tower as its language stream and CLIP relevance maps as its grounding maps."""

    name = LABEL
    label = LABEL
    Options = CliportClipOptions
    conditioning = "clip-sentence"
    # push_reach follows the profile's (and ``--model``), as ``cliport_clip_model_config`` says
    fixed_settings = tuple(name for name in CliportAction.fixed_settings if name != "push_reach")

    def load_encoder(self, options: CliportOptions) -> None:
        """Load the CLIP weights the checkpoint records (same SHA-256) with its recorded map settings."""
        assert isinstance(options, CliportClipOptions)
        recorded = self.metadata.get(CLIP_CONFIG_KEY)
        problem = (
            f"{self.checkpoint}: not a {LABEL} checkpoint ({CLIP_CONFIG_KEY}: {', '.join(RECORDED_FIELDS)})"
        )
        if not isinstance(recorded, dict) or set(recorded) != set(RECORDED_FIELDS):
            raise DataError(problem)
        try:
            config = MaskCLIPConfig(
                **recorded,
                checkpoint=options.clip_checkpoint,
                device=options.device,
                image_cache_size=options.image_cache_size,
            )
        except ConfigError:
            raise DataError(problem) from None
        self.towers = ClipTowers.load(config, self.metadata.get(ENCODER_KEY), str(self.checkpoint))
        if self.towers.dim != self.config.sentence_dim:
            raise DataError(
                f"{self.checkpoint}: its model reads {self.config.sentence_dim}-d sentences, "
                f"but these CLIP weights embed in {self.towers.dim}-d"
            )

    def encode(self, sentences: list[str]) -> np.ndarray:
        """(N, D) unit CLIP text embeddings of ``sentences``."""
        return self.towers.encode(sentences)

    def act_batch(self, requests: list[ActionRequest]) -> list[ActionResult]:
        """The relevance map of each request's instruction as both its maps, then ``cliport``'s forward pass."""
        embeddings = self.embed([r.obs.instruction for r in requests])
        maps = self.towers.relevance([r.obs.rgb for r in requests], embeddings)
        grounded = [
            replace(r, pick_mask=m, place_mask=m, action=primitive_constant(self.primitive(r), self.config))
            for r, m in zip(requests, maps, strict=True)
        ]
        return super().act_batch(grounded)
