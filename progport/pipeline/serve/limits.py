"""The limits of one ``progport serve`` request, checked before the work they bound."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

MIB = 1 << 20
DEFAULT_MAX_BODY_MB = 8.0
"""A request is two base64 files: a 320x160 PNG (about 50-150 KiB) and a (320, 160) .npy (200 KiB in
float32, 400 KiB in float64), 4/3 larger in base64: under 1 MiB; 8 leaves room for uncompressed images."""
MAX_BODY_MB = 1024.0


class ServeLimits(BaseModel):
    """``max_body_mb``: the largest request body in MiB (over it: 413, refused from its Content-Length
    before it is read, or as soon as a streamed body passes it). Images are checked from their header:
    exactly the 320x160 grid, before their pixels are decoded; instructions by the parser's length limits."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_body_mb: float = Field(default=DEFAULT_MAX_BODY_MB, gt=0.0, le=MAX_BODY_MB)

    @property
    def max_body_bytes(self) -> int:
        """``max_body_mb`` in bytes."""
        return int(self.max_body_mb * MIB)
