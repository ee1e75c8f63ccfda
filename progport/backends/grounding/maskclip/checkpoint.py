"""Self-describing CLIP checkpoints: a safetensors state dict carrying its open_clip config as metadata.

A file written by ``save_clip_checkpoint`` loads with ``--clip-checkpoint PATH`` alone, whatever its
architecture (tiny random test models included): the loader reads the config from the metadata
(``json.loads``, never code) and builds that model before loading the tensors.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Final

import torch
from safetensors import SafetensorError, safe_open
from safetensors.torch import save

from progport.errors import DataError
from progport.io import jsonfile
from progport.io.atomic import atomic_write_bytes
from progport.io.safetensors_header import canonical

ARCHITECTURE_KEY: Final = "progport.open_clip_config"
PROVENANCE_KEY: Final = "progport.provenance"  # how the weights were made (JSON), for `model info`


def save_clip_checkpoint(
    model: torch.nn.Module,
    path: str | Path,
    architecture: dict[str, Any],
    provenance: dict[str, Any] | None = None,
    dtype: torch.dtype = torch.float32,
) -> None:
    """Write ``model``'s state dict to ``path`` (.safetensors, atomically) with ``architecture`` (and
    ``provenance``) as metadata; floating tensors in ``dtype`` (half precision halves a shipped file)."""
    state = {
        key: (value.to(dtype) if value.is_floating_point() else value).detach().cpu().contiguous()
        for key, value in model.state_dict().items()
    }
    metadata = {ARCHITECTURE_KEY: json.dumps(architecture, sort_keys=True)}
    if provenance is not None:
        metadata[PROVENANCE_KEY] = json.dumps(provenance, sort_keys=True)
    atomic_write_bytes(path, canonical(save(state, metadata=metadata)))


def read_architecture(path: Path) -> dict[str, Any] | None:
    """The open_clip config stored in a safetensors file's metadata, or None when it holds none."""
    if path.suffix != ".safetensors":
        return None
    try:
        with safe_open(str(path), framework="pt") as handle:
            metadata = handle.metadata() or {}
    except (OSError, SafetensorError) as error:
        raise DataError(f"cannot read CLIP checkpoint {path}: {error}") from None
    text = metadata.get(ARCHITECTURE_KEY)
    if text is None:
        return None
    try:
        architecture = jsonfile.loads(text, f"CLIP checkpoint {path}: metadata {ARCHITECTURE_KEY}")
    except json.JSONDecodeError as error:
        raise DataError(
            f"CLIP checkpoint {path}: metadata {ARCHITECTURE_KEY} is not JSON ({error})"
        ) from None
    if not isinstance(architecture, dict):
        raise DataError(f"CLIP checkpoint {path}: metadata {ARCHITECTURE_KEY} is not a JSON object")
    return architecture
