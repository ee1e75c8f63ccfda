"""An ``ActRequest`` -> a checked ``Observation``: base64, image and array checked in that order, each
problem one ``ProgportError`` naming the field (the server answers it as 400 ``{"error": ...}``)."""

from __future__ import annotations

import base64
import binascii

from progport.core import workspace
from progport.core.records import Observation
from progport.errors import ConfigError
from progport.io.arrays import read_npy_bytes
from progport.io.images import read_rgb_bytes
from progport.pipeline.api import checked_observation
from progport.pipeline.serve.schema import ActRequest


def checked_instruction(text: str) -> str:
    """``text`` as an instruction: encodable as UTF-8 (JSON may escape a lone surrogate) and within the
    parser's length limits, else one ConfigError."""
    from progport.ccg.parser import ParserConfig

    try:
        text.encode("utf-8")
    except UnicodeEncodeError as err:
        raise ConfigError(
            f"instruction: unpaired surrogate U+{ord(text[err.start]):04X} at character {err.start}"
        ) from None
    if not text.strip():
        raise ConfigError("instruction: expected a non-empty string")
    problem = ParserConfig().length_problem(text)
    if problem is not None:
        raise ConfigError(f"instruction: {problem}")
    return text


def file_bytes(field: str, text: str) -> bytes:
    """The bytes of a base64 field (standard alphabet, padded; whitespace refused), else one ConfigError."""
    try:
        return base64.b64decode(text, validate=True)
    except (binascii.Error, ValueError) as err:
        raise ConfigError(f"{field}: not base64 ({err})") from None


def observation_of(request: ActRequest) -> Observation:
    """The request's heightmap as an ``Observation`` (``checked_observation``: shapes, dtypes, finite
    heights within ``MAX_HEIGHT_M``)."""
    instruction = checked_instruction(request.instruction)
    shape = (workspace.HEIGHT, workspace.WIDTH)
    rgb = read_rgb_bytes(file_bytes("rgb", request.rgb), shape, "rgb")
    height = read_npy_bytes(file_bytes("height", request.height), "height", "fiu", "heights must be real numbers")
    return checked_observation(rgb, height, instruction)
