"""Byte-stable safetensors files: the header's metadata in sorted order.

``safetensors`` serialises ``__metadata__`` from a hash map, so the same tensors and metadata give
files whose headers list the metadata in another order on every run: a training's checkpoint would
not be byte-identical across runs of the same seed. ``canonical`` rewrites the header with the
metadata sorted, the tensor entries (already in a fixed order) and every data byte untouched.
"""

from __future__ import annotations

import json

_LENGTH_BYTES = 8  # the header's length, a little-endian u64, opens the file
_ALIGN = 8  # the data after the header starts on a multiple of 8, padded with spaces


def canonical(data: bytes) -> bytes:
    """``data`` (a safetensors file's bytes) with its ``__metadata__`` keys in sorted order."""
    size = int.from_bytes(data[:_LENGTH_BYTES], "little")
    header = json.loads(data[_LENGTH_BYTES : _LENGTH_BYTES + size])
    metadata = header.get("__metadata__")
    if not isinstance(metadata, dict):
        return data
    ordered = {"__metadata__": dict(sorted(metadata.items()))}
    ordered.update((key, value) for key, value in header.items() if key != "__metadata__")
    text = json.dumps(ordered, separators=(",", ":"), ensure_ascii=False).encode()
    padded = text + b" " * (-(_LENGTH_BYTES + len(text)) % _ALIGN)
    return len(padded).to_bytes(_LENGTH_BYTES, "little") + padded + data[_LENGTH_BYTES + size :]
