"""A run configuration with its file paths replaced by what they hold, for location-free fingerprints.

An episode log's fingerprint named the checkpoint folder, lexicon and CLIP weights by absolute path,
so a copied (or moved) ``--out`` folder replayed every evaluation. Here every path a configuration
holds (``parser.lexicon`` and each backend option its ``Options`` model types as a ``Path``) becomes
what the file holds; a folder stands for the ``model.safetensors`` it holds (a training run folder,
as the transporter and learned backends read it), and a backend option ``builtin`` for the shipped
stand-in CLIP file. Only a path that names nothing keeps its text.

What a file holds is what decides the policy (``file_content``, issue 28): a sealed progport
checkpoint (transporter, baselines, learned grounding) counts by the digest of its tensors, computed
here, and its header (model config, metadata) less the provenance entries a re-stamp rewrites
(``PROVENANCE_KEYS``: trained_on, selected_by, notes), so re-stamping a model resumes its logs; any
other file (plain CLIP weights, a lexicon) by its SHA-256. ``by_bytes=True`` gives the contents as
marks before issue 28 counted them (every file by its SHA-256, ``builtin`` by its name).
"""

from __future__ import annotations

import functools
import json
import types
import typing
from pathlib import Path
from typing import Any

from progport.io.atomic import sha256_file

RUN_MODEL_FILE = "model.safetensors"  # what a run folder given as a checkpoint stands for
# header ``metadata`` entries of a sealed checkpoint that say where a model came from, not what it does:
# ``progport select --stamp`` and benchmarks/stamp_shipped_provenance.py rewrite them, tensors untouched
PROVENANCE_KEYS = frozenset({"trained_on", "selected_by", "restamped", "note", "notes", "date"})
MAX_HEADER = 100_000_000  # bytes of a safetensors JSON header (the format's own limit)


def portable_paths(dumped: dict[str, Any], by_bytes: bool = False) -> dict[str, Any]:
    """``dumped`` (a ``RunConfig.model_dump(mode="json")``, less some keys) with its paths as contents
    (``by_bytes``: as marks before issue 28 counted them, see the module docstring)."""
    out = dict(dumped)
    parser = out.get("parser")
    if isinstance(parser, dict) and parser.get("lexicon") is not None:
        out["parser"] = {**parser, "lexicon": path_content(parser["lexicon"], by_bytes)}
    for kind in ("grounding", "action"):
        section = out.get(kind)
        if not isinstance(section, dict):
            continue
        options = dict(section.get("options") or {})
        for key in path_fields(kind, str(section.get("name"))):
            if isinstance(options.get(key), str):
                options[key] = path_content(options[key], by_bytes) if by_bytes else weights_content(options[key])
        out[kind] = {**section, "options": options}
    return out


def weights_content(value: str) -> dict[str, Any]:
    """``path_content`` of a backend's weights option, where ``builtin`` names the shipped stand-in CLIP
    (what ``--clip-checkpoint builtin`` loads): keyed by that file's content, not by the word."""
    from progport.backends.grounding.maskclip.builtin import FILE_NAME, WEIGHTS_DIR, is_builtin

    if is_builtin(value):
        shipped = WEIGHTS_DIR / FILE_NAME
        return path_content(str(shipped)) if shipped.is_file() else {"missing": value}
    return path_content(value)


def path_content(value: str, by_bytes: bool = False) -> dict[str, Any]:
    """What the path ``value`` holds: ``file_content`` of its file (a folder: its ``model.safetensors``)."""
    path = Path(value)
    target = path / RUN_MODEL_FILE if path.is_dir() else path
    if target.is_file():
        return {**file_content(target, by_bytes), "folder": path.is_dir()}
    return {"missing": value}


def file_content(path: Path, by_bytes: bool = False) -> dict[str, Any]:
    """What the file ``path`` holds for the policy: a sealed progport checkpoint's ``sealed_content``,
    any other file's ``{"sha256": ...}`` (``by_bytes``: every file's). Memoised by the file's identity
    (path, inode, size, modification time): an experiment keys many cells by the same CLIP weights."""
    stat = path.stat()
    key = (str(path.resolve()), stat.st_ino, stat.st_size, stat.st_mtime_ns, by_bytes)
    return dict(json.loads(_file_content(*key)))


@functools.lru_cache(maxsize=32)
def _file_content(path: str, inode: int, size: int, mtime_ns: int, by_bytes: bool) -> str:
    """``file_content`` as JSON text (an immutable memo; the stat values only key it)."""
    sealed = None if by_bytes else sealed_content(Path(path))
    return json.dumps(sealed if sealed is not None else {"sha256": sha256_file(Path(path))}, sort_keys=True)


def sealed_content(path: Path) -> dict[str, Any] | None:
    """What decides the behaviour of the sealed model file ``path``: its format, the digest of its tensors
    (computed from them: the recorded ``tensors_sha256`` is not checked on load) and its header less the
    ``metadata`` entries in ``PROVENANCE_KEYS``. None for any other file, or one that does not verify
    (its SHA-256 then stands for it, and loading it names the damage)."""
    if not _safetensors_like(path):
        return None  # a lexicon or a TorchScript archive: torch is not even imported
    from progport.backends import sealed
    from progport.errors import DataError

    form = sealed.file_format(path)
    if form is None:
        return None
    try:
        tensors, header = sealed.read_tensors(path, form, "model")
    except DataError:  # not a sealed model file (a plain CLIP state dict), or a damaged one
        return None
    metadata = header.get("metadata")
    if isinstance(metadata, dict):
        header = {**header, "metadata": {k: v for k, v in metadata.items() if k not in PROVENANCE_KEYS}}
    return {"format": form, "tensors_sha256": sealed.tensor_digest(tensors), "header": header}


def _safetensors_like(path: Path) -> bool:
    """Whether ``path`` opens as a safetensors file does: a plausible header size, then a JSON object."""
    try:
        with path.open("rb") as handle:
            head = handle.read(9)
    except OSError:
        return False
    size = int.from_bytes(head[:8], "little")
    return len(head) == 9 and head[8:] == b"{" and 0 < size <= min(MAX_HEADER, path.stat().st_size - 8)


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
