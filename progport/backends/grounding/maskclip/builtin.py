"""The shipped stand-in CLIP (``--clip-checkpoint builtin``): pretrained here by ``progport clip pretrain``.

``weights/standin.safetensors`` is an ordinary self-describing CLIP file (architecture in its
metadata); ``weights/standin.json`` records its SHA-256, size and how it was made, and the file is
checked against it on every load. Real CLIP weights, when given, always take precedence; without any,
MaskCLIP falls back to this file with a notice (docs/vl-pretraining.md says what it has seen).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Final

from progport.errors import DataError

BUILTIN: Final = "builtin"
WEIGHTS_DIR: Final = Path(__file__).resolve().parent / "weights"
FILE_NAME: Final = "standin.safetensors"
RECORD_NAME: Final = "standin.json"


def names_standin(value: str | Path) -> bool:
    """Whether a checkpoint option names the shipped stand-in: ``builtin``, or the path of its file."""
    if is_builtin(value):
        return True
    try:
        return Path(value).expanduser().resolve() == (WEIGHTS_DIR / FILE_NAME).resolve()
    except (OSError, RuntimeError):
        return False


def is_builtin(value: str | Path) -> bool:
    """Whether a checkpoint option names the shipped stand-in."""
    return str(value).strip().lower() == BUILTIN


def builtin_available(directory: Path = WEIGHTS_DIR) -> bool:
    """Whether ``directory`` (this install's weights folder) holds the stand-in file and its record."""
    return (directory / FILE_NAME).is_file() and (directory / RECORD_NAME).is_file()


def builtin_record(directory: Path = WEIGHTS_DIR) -> dict[str, Any]:
    """The stand-in's record (sha256, bytes, provenance); DataError if it is missing or unreadable."""
    path = directory / RECORD_NAME
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise DataError(f"the builtin CLIP stand-in's record {path} is unreadable ({err})") from None
    if not isinstance(record, dict) or not isinstance(record.get("sha256"), str):
        raise DataError(f"{path}: not a stand-in record (no sha256)")
    return record


def builtin_path(directory: Path = WEIGHTS_DIR) -> Path:
    """The verified stand-in file; DataError when it is not shipped or differs from its record."""
    path = directory / FILE_NAME
    if not builtin_available(directory):
        raise DataError(
            f"this install has no builtin CLIP stand-in ({path} is missing): pass --clip-checkpoint PATH "
            "(e.g. the model.safetensors of a progport clip pretrain run)"
        )
    if hashlib.sha256(path.read_bytes()).hexdigest() != builtin_record(directory)["sha256"]:
        raise DataError(f"{path} does not match its recorded SHA-256 in {directory / RECORD_NAME} (damaged)")
    return path
