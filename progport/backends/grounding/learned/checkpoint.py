"""Learned-grounding checkpoints: one sealed safetensors file (weights, config, concept embeddings).

The embeddings of the training concepts travel with the weights, so grounding a seen word needs no
text encoder; the encoder's identity (package and weights SHA-256) is recorded to refuse a mismatch.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import torch
from pydantic import ValidationError

from progport.backends import sealed
from progport.backends.grounding.learned.config import NetConfig
from progport.backends.grounding.learned.model import GroundingNet
from progport.backends.text import minilm
from progport.errors import ConfigError, DataError

FORMAT: Final = "progport-grounding"
MODEL_FILE: Final = "model.safetensors"
SHIPPED: Final = Path(__file__).parent / "checkpoints" / "default.safetensors"
ENCODER: Final = {"package": minilm.PACKAGE, "weights_sha256": minilm.WEIGHTS_SHA256}


@dataclass(frozen=True)
class LoadedGrounding:
    """A network in eval mode, the embeddings it was trained with, and the run's metadata."""

    net: GroundingNet
    embeddings: dict[str, np.ndarray]
    metadata: dict[str, Any]
    path: Path


def resolve(path: str | Path | None) -> Path:
    """A file, a run folder (its ``model.safetensors``) or None (the shipped default)."""
    target = SHIPPED if path is None else Path(path)
    if target.is_dir():
        target = target / MODEL_FILE
    if not target.is_file():
        raise ConfigError(f"learned grounding checkpoint not found: {target}")
    return target


def save(path: Path, net: GroundingNet, embeddings: dict[str, np.ndarray], metadata: dict[str, Any]) -> None:
    """Atomically write weights, config, concept embeddings and metadata to ``path``."""
    words = sorted(embeddings)
    tensors = {f"model.{k}": v for k, v in net.state_dict().items()}
    tensors["text.embeddings"] = torch.from_numpy(np.stack([embeddings[w] for w in words]).astype(np.float32))
    header = {"config": net.config.model_dump(mode="json"), "concepts": words, "encoder": ENCODER,
              "metadata": metadata}  # fmt: skip
    sealed.write_tensors(path, tensors, FORMAT, "model", header)


def load(path: str | Path | None = None, device: str | torch.device = "cpu") -> LoadedGrounding:
    """Read and verify a checkpoint (None: the shipped one); any damage is a DataError naming the file."""
    target = resolve(path)
    tensors, header = sealed.read_tensors(target, FORMAT, "model")
    if header.get("encoder") != ENCODER:
        raise DataError(f"{target} was trained with text encoder {header.get('encoder')}, not {ENCODER}")
    metadata = sealed.header_dict(header, "metadata", target, required=False)
    if "vocabulary" in metadata:  # the words it was trained on (seen), read by the grounder and eval
        sealed.string_list(metadata["vocabulary"], target, "metadata.vocabulary")
    words = sealed.string_list(header.get("concepts"), target, "concepts")
    try:
        config = NetConfig(**sealed.header_dict(header, "config", target))
        table = tensors.pop("text.embeddings").numpy()
        net = GroundingNet(config)
        net.load_state_dict({k[len("model.") :]: v for k, v in tensors.items()}, strict=True)
    except (KeyError, TypeError, ValidationError, RuntimeError) as err:
        raise DataError(
            f"{target}: not a learned grounding checkpoint this progport can read ({err})"
        ) from None
    if table.shape != (len(words), config.text_dim):
        raise DataError(f"{target}: {table.shape} concept embeddings for {len(words)} concepts")
    return LoadedGrounding(
        net.to(device).eval(), dict(zip(words, table, strict=True)), dict(metadata), target
    )


def load_start(path: str | Path, config: NetConfig) -> LoadedGrounding:
    """The checkpoint a fine-tuning run starts from (``--init``); another network than ``config`` is refused."""
    loaded = load(path)
    if loaded.net.config != config:
        raise ConfigError(
            f"--init {loaded.path}: its network settings differ from this run's (give the --net it was "
            "trained with)"
        )
    return loaded
