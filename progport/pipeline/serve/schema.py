"""The JSON bodies ``progport serve`` reads (pydantic, unknown keys refused); answers are the records
``progport act`` and ``progport parse --json`` print, built by the same functions."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, StrictStr


class ParseRequest(BaseModel):
    """``POST /parse``: one instruction."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    instruction: StrictStr


class ActRequest(BaseModel):
    """``POST /act``: the instruction and the top-down heightmap as two base64 files.

    ``rgb``: base64 of an image file (PNG, or any 8/16-bit or float image ``progport act --rgb``
    reads), 160 wide x 320 high. ``height``: base64 of a ``.npy`` file (format 1.0-3.0, float or int,
    either byte order, C or Fortran order) of shape (320, 160), metres above the table.
    ``min_confidence``: abstain below it (0-1; 0: never; absent: the server's ``--min-confidence``).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    instruction: StrictStr
    rgb: StrictStr
    height: StrictStr
    min_confidence: float | None = Field(default=None, strict=True)
