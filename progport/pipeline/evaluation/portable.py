"""A run configuration with its file paths replaced by what they hold, for location-free fingerprints.

An episode log's fingerprint named the checkpoint folder, lexicon and CLIP weights by absolute path,
so a copied (or moved) ``--out`` folder replayed every evaluation. Here every path a configuration
holds (``parser.lexicon`` and each backend option its ``Options`` model types as a ``Path``) becomes
the SHA-256 of the file; a folder stands for the ``model.safetensors`` it holds (a training run
folder, as the transporter and learned backends read it). Only a path that names nothing keeps its
text.
"""

from __future__ import annotations

import types
import typing
from pathlib import Path
from typing import Any

from progport.io.atomic import sha256_file

RUN_MODEL_FILE = "model.safetensors"  # what a run folder given as a checkpoint stands for


def portable_paths(dumped: dict[str, Any]) -> dict[str, Any]:
    """``dumped`` (a ``RunConfig.model_dump(mode="json")``, less some keys) with its paths as contents."""
    out = dict(dumped)
    parser = out.get("parser")
    if isinstance(parser, dict) and parser.get("lexicon") is not None:
        out["parser"] = {**parser, "lexicon": path_content(parser["lexicon"])}
    for kind in ("grounding", "action"):
        section = out.get(kind)
        if not isinstance(section, dict):
            continue
        options = dict(section.get("options") or {})
        for key in path_fields(kind, str(section.get("name"))):
            if isinstance(options.get(key), str):
                options[key] = path_content(options[key])
        out[kind] = {**section, "options": options}
    return out


def path_content(value: str) -> dict[str, Any]:
    """What the path ``value`` holds: its file's SHA-256 (a folder: its ``model.safetensors``)."""
    path = Path(value)
    target = path / RUN_MODEL_FILE if path.is_dir() else path
    if target.is_file():
        return {"sha256": sha256_file(target), "folder": path.is_dir()}
    return {"missing": value}


def path_fields(kind: str, name: str) -> tuple[str, ...]:
    """The options of backend ``name`` (``kind``: grounding or action) whose type is a ``Path``."""
    from progport.backends.action.base import ACTION
    from progport.backends.grounding.base import GROUNDING

    registry = GROUNDING if kind == "grounding" else ACTION
    try:
        options = getattr(registry.get(name), "Options", None)
    except KeyError:  # an unknown name: validated elsewhere
        return ()
    fields = getattr(options, "model_fields", {})
    return tuple(sorted(key for key, field in fields.items() if _is_path(field.annotation)))


def _is_path(annotation: Any) -> bool:
    if annotation is Path:
        return True
    origin = typing.get_origin(annotation)
    return origin in (typing.Union, types.UnionType) and Path in typing.get_args(annotation)
