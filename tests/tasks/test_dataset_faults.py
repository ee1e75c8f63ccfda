"""Damaged episode files: every byte flip or truncation is a DataError naming the file, or changes nothing.

The episode is a real oracle recording (packing-shapes, one step, about 8 KB). A flip that lands on
bytes the reader never uses (zip header fields such as timestamps, the central directory's copies,
deflate padding bits) must give back the identical episode; any other flip, and every truncation,
must raise ``DataError`` with the file's path in the message (never TokenError, NotImplementedError,
RuntimeError, MemoryError...).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from progport.errors import DataError
from progport.tasks.dataset import ARRAYS, Episode, encode, load_episode
from progport.tasks.demonstrator_run import run_demonstrator
from progport.tasks.env import TabletopEnv

MakeEnv = Callable[..., TabletopEnv]
FIELDS = ("task", "split", "seed", "renderer", "primitives", "instructions", "objects", "extra")


@pytest.fixture(scope="module")
def episode(make_env: MakeEnv) -> Episode:
    result = run_demonstrator(make_env("packing-shapes", "test"), 10001, record=True)
    assert result.success and result.episode is not None
    return result.episode


@pytest.fixture(scope="module")
def original(episode: Episode, tmp_path_factory: pytest.TempPathFactory) -> tuple[bytes, Episode]:
    """The encoded file and the episode read back from it (what every harmless flip must give)."""
    data = encode(episode)
    path = tmp_path_factory.mktemp("orig") / "episode-010001.npz"
    path.write_bytes(data)
    return data, load_episode(path)


def assert_identical(a: Episode, b: Episode) -> None:
    for name in FIELDS:
        assert getattr(a, name) == getattr(b, name), name
    for name in ("rgb", "height", "segm", "pick_target", "place_target", "actions", "rewards"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y), name


def load_damaged(tmp_path: Path, data: bytes) -> Episode | None:
    """Load ``data`` from a file; None if it raised DataError naming that file (anything else fails)."""
    path = tmp_path / "episode-000123.npz"
    path.write_bytes(data)
    try:
        return load_episode(path)
    except DataError as err:
        assert str(path) in str(err)
        assert "\n" not in str(err)
        return None


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(position=st.floats(0, 1, exclude_max=True), mask=st.integers(1, 255))
def test_byte_flips_are_data_errors_or_harmless(
    original: tuple[bytes, Episode], tmp_path: Path, position: float, mask: int
) -> None:
    data, episode = original
    damaged = bytearray(data)
    damaged[int(position * len(data))] ^= mask
    loaded = load_damaged(tmp_path, bytes(damaged))
    if loaded is not None:
        assert_identical(loaded, episode)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(length=st.floats(0, 1, exclude_max=True))
def test_truncations_are_always_data_errors(
    original: tuple[bytes, Episode], tmp_path: Path, length: float
) -> None:
    data, _ = original
    assert load_damaged(tmp_path, data[: int(length * len(data))]) is None


def test_the_flips_that_escaped_before_are_data_errors(
    original: tuple[bytes, Episode], tmp_path: Path
) -> None:
    """Regressions of the old reader: npy header tokens, the zip version, the encryption flag."""
    data, _ = original
    central = data.find(b"PK\x01\x02")  # the first central-directory entry (rgb.npy)
    cases = {
        "version needed": (central + 6, 0xFF),  # NotImplementedError: zip file version 23.5
        "encryption flag": (central + 8, 0x01),  # RuntimeError: File 'rgb.npy' is encrypted
    }
    for name, (offset, mask) in cases.items():
        damaged = bytearray(data)
        damaged[offset] ^= mask
        assert load_damaged(tmp_path, bytes(damaged)) is None, name
    # tokenize.TokenError: a quote opened in the .npy header dict (valid CRC, so only the parser sees it)
    members = _members(data)
    members["rewards"] = members["rewards"].replace(b"'shape'", b"'''ape'", 1)
    assert load_damaged(tmp_path, _zip(members)) is None


def _members(data: bytes) -> dict[str, bytes]:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return {info.filename[: -len(".npy")]: zf.read(info) for info in zf.infolist()}


def _zip(members: dict[str, bytes]) -> bytes:
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, raw in members.items():
            zf.writestr(f"{name}.npy", raw)
    return buffer.getvalue()


def _npy(arr: np.ndarray) -> bytes:
    out = io.BytesIO()
    np.lib.format.write_array(out, arr, allow_pickle=False)
    return out.getvalue()


def _meta(data: bytes) -> dict[str, object]:
    raw = _members(data)["meta"]
    return json.loads(np.lib.format.read_array(io.BytesIO(raw)).tobytes())


def _with_meta(data: bytes, meta: object) -> bytes:
    members = _members(data)
    members["meta"] = _npy(np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))
    return _zip(members)


def test_edited_metadata_fails_the_checksum(original: tuple[bytes, Episode], tmp_path: Path) -> None:
    """Re-zipped with valid CRCs: only the checksum over the metadata can see the edit."""
    data, _ = original
    meta = _meta(data)
    meta["instructions"] = ["pack the pentagon in the brown box"] * len(meta["instructions"])  # type: ignore[arg-type]
    path = tmp_path / "episode-000001.npz"
    path.write_bytes(_with_meta(data, meta))
    with pytest.raises(DataError, match="checksum mismatch") as err:
        load_episode(path)
    assert str(path) in str(err.value)


def _version_1(data: bytes, edit: Callable[[dict[str, object]], None] = lambda m: None) -> bytes:
    """The file as format version 1 wrote it: the same arrays, ``sha256`` over the arrays only."""
    members = _members(data)
    arrays = {name: np.lib.format.read_array(io.BytesIO(members[name])) for name in ARRAYS}
    h = hashlib.sha256()
    for name in ARRAYS:
        arr = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{arr.dtype.str}:{arr.shape};".encode())
        h.update(arr.tobytes())
    meta = _meta(data)
    meta.update(format_version=1, sha256=h.hexdigest())
    edit(meta)
    return _with_meta(data, meta)


def test_version_1_files_still_load(original: tuple[bytes, Episode], tmp_path: Path) -> None:
    data, episode = original
    loaded = load_damaged(tmp_path, _version_1(data))
    assert loaded is not None
    assert_identical(loaded, episode)
    members = _members(_version_1(data))
    members["rewards"] = _npy(np.zeros(episode.steps))  # version 1 still checks its arrays
    assert load_damaged(tmp_path, _zip(members)) is None


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m.pop("objects"), "malformed episode file .meta 'objects' is not a list of 2"),
        (lambda m: m.update(instructions="pack"), "meta 'instructions' is not a list"),
        (lambda m: m.update(seed="ten"), "malformed episode metadata .ValueError"),
        (lambda m: m.update(objects=[[{"id": 1}], []]), "malformed episode metadata .KeyError"),
        (lambda m: m.update(height_scale=-1), "height_scale"),
        (lambda m: m.update(extra=[]), "extra is not a JSON object"),
        (lambda m: m.update(format_version=None), "format version None is not supported"),
    ],
)
def test_malformed_metadata_is_one_clear_line(
    original: tuple[bytes, Episode], tmp_path: Path, edit: Callable[[dict[str, object]], None], message: str
) -> None:
    """Metadata a writer got wrong (checksum valid, as version 1 files do not cover it)."""
    data, _ = original
    path = tmp_path / "episode-000001.npz"
    path.write_bytes(_version_1(data, edit))
    with pytest.raises(DataError, match=message) as err:
        load_episode(path)
    assert str(path) in str(err.value)
    path.write_bytes(_with_meta(data, [1, 2]))
    with pytest.raises(DataError, match="metadata is not a JSON object"):
        load_episode(path)


def test_absurd_sizes_are_refused_without_allocating(original: tuple[bytes, Episode], tmp_path: Path) -> None:
    data, _ = original
    members = _members(data)
    raw = members["rgb"]
    header_end = raw.index(b"\n") + 1
    header = raw[:header_end].decode("latin1")
    huge = header.replace(header[header.index("(") : header.index(")") + 1], "(100000000000, 320, 160, 3)")
    huge = huge[: len(header) - 1].ljust(len(header) - 1) + "\n"  # keep the header length
    members["rgb"] = huge.encode("latin1") + raw[header_end:]
    path = tmp_path / "episode-000001.npz"
    path.write_bytes(_zip(members))
    with pytest.raises(DataError, match=r"header says \(100000000000, 320, 160, 3\)") as err:
        load_episode(path)
    assert str(path) in str(err.value)
    # a member whose declared size deflate could never produce from its compressed bytes
    damaged = bytearray(data)
    central = data.find(b"PK\x01\x02")
    damaged[central + 24 : central + 28] = (2**31).to_bytes(4, "little")  # uncompressed size
    assert load_damaged(tmp_path, bytes(damaged)) is None
