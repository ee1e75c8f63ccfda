"""Checkpoints are byte-identical across runs: safetensors' metadata order is fixed by ``canonical``."""

from __future__ import annotations

import hashlib
from pathlib import Path

import torch
from safetensors.torch import load, save

from progport.backends.sealed import read_tensors, write_tensors
from progport.io.safetensors_header import canonical

HEADER = {f"field_{i}": {"value": i, "text": "Ω" * i} for i in range(12)}


def test_the_same_checkpoint_written_again_has_the_same_bytes(tmp_path: Path) -> None:
    # safetensors orders the metadata by a hash map's random state, new on every save: without
    # canonical() these eight files would differ
    tensors = {"w": torch.arange(6.0).reshape(2, 3), "b": torch.ones(3)}
    paths = [tmp_path / f"{i}.safetensors" for i in range(8)]
    for path in paths:
        write_tensors(path, tensors, "test-form", "test", HEADER)
    assert len({hashlib.sha256(path.read_bytes()).hexdigest() for path in paths}) == 1
    loaded, _ = read_tensors(paths[0], "test-form", "test")  # the seal still verifies
    assert torch.equal(loaded["w"], tensors["w"])


def test_canonical_sorts_the_metadata_and_keeps_tensors_and_text() -> None:
    metadata = {key: f"ünïcode {key}" for key in "qwertyuiop"}
    tensors = {"a": torch.arange(5, dtype=torch.int64), "z": torch.rand(3, 4)}
    data = canonical(save(tensors, metadata=metadata))
    size = int.from_bytes(data[:8], "little")
    assert (8 + size) % 8 == 0
    header = data[8 : 8 + size].decode()
    positions = [header.index(f'"{key}":') for key in sorted(metadata)]
    assert positions == sorted(positions)
    assert "ünïcode" in header  # written as UTF-8, as safetensors writes it
    loaded = load(data)
    assert torch.equal(loaded["a"], tensors["a"]) and torch.equal(loaded["z"], tensors["z"])
    assert canonical(data) == data
