"""Checkpoint integrity: the SHA-256 covers every byte (header included); damage is one clear DataError.

Format version 2 digests the whole file, so unlike episode files there is no harmless flip: every
single-byte change, anywhere, and every truncation must raise ``DataError`` naming the file.
Version 1 files (digest over the tensors only) still load with their old check.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.model import build_model
from progport.backends.action.transporter.model_io import (
    load_model,
    read_tensors,
    save_model,
    upgrade_file,
    write_tensors,
)
from progport.backends.sealed import tensor_digest
from progport.errors import DataError, DivergedError

SHIPPED = Path(__file__).parents[2] / "progport/backends/action/transporter/checkpoints/default.safetensors"
TINY = TransporterConfig(
    height=32, width=16, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    path = tmp_path_factory.mktemp("ckpt") / "model.safetensors"
    save_model(path, build_model(TINY, seed=3), {"tasks": ["packing-shapes"], "demos": 2})
    return path.read_bytes()


def refused(tmp_path: Path, data: bytes, match: str | None = None) -> str:
    """The DataError message of loading ``data`` (it must name the file and be one line)."""
    path = tmp_path / "damaged.safetensors"
    path.write_bytes(data)
    with pytest.raises(DataError, match=match) as err:
        load_model(path)
    message = str(err.value)
    assert str(path) in message and "\n" not in message
    return message


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(position=st.floats(0, 1, exclude_max=True), mask=st.integers(1, 255))
def test_every_byte_flip_is_a_data_error(
    checkpoint: bytes, tmp_path: Path, position: float, mask: int
) -> None:
    damaged = bytearray(checkpoint)
    damaged[int(position * len(checkpoint))] ^= mask
    refused(tmp_path, bytes(damaged))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(length=st.floats(0, 1, exclude_max=True))
def test_every_truncation_is_a_data_error(checkpoint: bytes, tmp_path: Path, length: float) -> None:
    refused(tmp_path, checkpoint[: int(length * len(checkpoint))])


def test_flips_in_the_header_padding_and_config_are_caught(checkpoint: bytes, tmp_path: Path) -> None:
    """What the tensor-only digest missed: JSON-neutral padding changes and config edits."""
    size = int.from_bytes(checkpoint[:8], "little")
    header = checkpoint[8 : 8 + size]
    if header.endswith(b" "):  # safetensors pads the header with spaces; a tab parses the same
        refused(tmp_path, checkpoint[: 7 + size] + b"\t" + checkpoint[8 + size :], "header does not match")
    edited = checkpoint.replace(b'\\"put\\"', b'\\"puu\\"', 1)
    assert edited != checkpoint
    refused(tmp_path, edited, "was edited: its header does not match")


@pytest.mark.skipif(not SHIPPED.is_file(), reason="this install ships no checkpoint")
def test_the_shipped_checkpoint_is_sealed_over_its_header(tmp_path: Path) -> None:
    data = SHIPPED.read_bytes()
    size = int.from_bytes(data[:8], "little")
    meta = json.loads(data[8 : 8 + size])["__metadata__"]
    assert meta["format_version"] == "2" and len(meta["sha256"]) == 64
    model, _ = load_model(SHIPPED)
    assert "put" in model.config.actions
    assert data.count(b'\\"put\\"') == 1  # the bug report's edit: "put" -> "puu" in the config
    refused(tmp_path, data.replace(b'\\"put\\"', b'\\"puu\\"'), "header does not match the SHA-256")


def _version_1(tensors: dict[str, torch.Tensor], header: Mapping[str, object], kind: str = "model") -> bytes:
    """A file as format version 1 wrote it (the digest over the tensors only)."""
    meta = {key: json.dumps(value) for key, value in header.items()}
    meta.update(
        format="progport-transporter", format_version="1", kind=kind, tensors_sha256=tensor_digest(tensors)
    )
    return st_save(tensors, metadata=meta)


def test_version_1_checkpoints_still_load_and_upgrade_bit_identically(tmp_path: Path) -> None:
    model = build_model(TINY, seed=4)
    header = {"config": TINY.model_dump(mode="json"), "metadata": {"demos": 7}}
    old = tmp_path / "old.safetensors"
    old.write_bytes(_version_1(model.state_dict(), header))
    loaded, meta = load_model(old)
    assert meta == {"demos": 7} and loaded.config == TINY
    damaged = bytearray(old.read_bytes())
    damaged[-3] ^= 0x10  # inside the last tensor: version 1 still checks its tensors
    refused(tmp_path, bytes(damaged), "tensors do not match")
    upgrade_file(old, "model", tmp_path / "new.safetensors")
    new = (tmp_path / "new.safetensors").read_bytes()
    assert b'"format_version":"2"' in new
    before, after = st_load(old.read_bytes()), st_load(new)
    assert before.keys() == after.keys()
    for name in before:
        assert before[name].dtype == after[name].dtype and torch.equal(before[name], after[name]), name
    assert load_model(tmp_path / "new.safetensors")[1] == {"demos": 7}


def _file(meta: dict[str, str] | None, tensors: dict[str, torch.Tensor] | None = None) -> bytes:
    return st_save(tensors if tensors is not None else {"x": torch.zeros(2)}, metadata=meta)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: b"", "not a safetensors file .0 bytes"),
        (lambda: (10**15).to_bytes(8, "little") + b"{}", "header size 1000000000000000"),
        (lambda: (7).to_bytes(8, "little") + b"[1,2,3]", "no string metadata"),
        (lambda: (4).to_bytes(8, "little") + b"{\xff\xfe}", "header is not JSON"),
        (lambda: (11).to_bytes(8, "little") + b'{"a": [1, 2', "header is not JSON"),
        (lambda: _file(None), "no string metadata"),
        (lambda: _file({"format": "progport-transporter", "kind": "model"}), "format version None"),
        (
            lambda: _file({"format": "other", "format_version": "2", "kind": "model"}),
            "not a progport transporter model",
        ),
        (lambda: _version_1({"x": torch.zeros(2)}, {"metadata": {}}), "lacks its model config"),
        (
            lambda: _version_1({"x": torch.zeros(2)}, {"config": [1], "metadata": {}}),
            "lacks its model config",
        ),
        (lambda: _version_1({"x": torch.zeros(2)}, {"config": {}, "metadata": 3}), "lacks its model config"),
        (lambda: _version_1({"x": torch.zeros(2)}, {"config": {"height": "tall"}}), r"\(config\): height"),
    ],
)
def test_malformed_headers_are_one_clear_line(tmp_path: Path, make: Callable[[], bytes], match: str) -> None:
    refused(tmp_path, make(), match)


def test_version_1_header_entries_that_are_not_json(tmp_path: Path) -> None:
    data = _version_1({"x": torch.zeros(2)}, {"config": {}})
    refused(tmp_path, data.replace(b'"config":"{}"', b'"config":"{]"'), "header entry 'config' is not JSON")


def test_training_state_sections_are_checked(tmp_path: Path) -> None:
    from progport.backends.action.transporter.train_state import read_state

    path = tmp_path / "checkpoint.safetensors"
    write_tensors(path, {"x": torch.zeros(1)}, "training-state", {"run": {}, "optimizer": {}, "counters": []})
    with pytest.raises(DataError, match="lacks its counters, sampler_rng section"):
        read_state(path)
    assert read_tensors(path, "training-state")[1]["counters"] == []


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_checkpoint_with_non_finite_weights_is_refused(tmp_path: Path, bad: float) -> None:
    """Issue 27 item 12: a NaN checkpoint (trained before training stopped at a non-finite loss) loaded and
    evaluated to IoU 0 with no warning; now it is one DataError naming the file and the tensor."""
    model = build_model(TINY, seed=3)
    state = {name: value.clone() for name, value in model.state_dict().items()}
    name = next(n for n, v in state.items() if v.is_floating_point())
    state[name].view(-1)[0] = bad  # written by hand: write_tensors itself refuses such weights
    data = _version_1(state, {"config": TINY.model_dump(mode="json"), "metadata": {}})
    refused(tmp_path, data, rf"tensor '{re.escape(name)}' holds NaN or infinite values")


def test_non_finite_weights_are_never_written_over_a_checkpoint(tmp_path: Path) -> None:
    path = tmp_path / "model.safetensors"
    model = build_model(TINY, seed=3)
    save_model(path, model)
    before = path.read_bytes()
    with torch.no_grad():
        next(model.parameters()).fill_(math.inf)  # finite loss, then weights overflowed by a huge step
    with pytest.raises(DivergedError, match=r"not written: tensor .* holds NaN or infinite values"):
        save_model(path, model)
    assert path.read_bytes() == before
