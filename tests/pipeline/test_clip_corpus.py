"""The CLIP pretraining corpus: its format on disk (checksums, versions) and ``progport clip corpus``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from progport.errors import DataError
from progport.pipeline.clip.corpus_format import (
    CORPUS_FORMAT,
    CORPUS_VERSION,
    MANIFEST,
    CorpusItem,
    CorpusManifest,
    CorpusReader,
    RegionCaption,
    shard_paths,
    write_shard,
)


def _items(count: int, seed: int = 0) -> list[CorpusItem]:
    """``count`` small random items with one square object each."""
    rng = np.random.default_rng(seed)
    items = []
    for _ in range(count):
        mask = np.zeros((8, 8), np.uint8)
        mask[1:4, 2:5] = 1
        image = rng.integers(0, 256, (8, 8, 3), dtype=np.uint8)
        items.append(CorpusItem(image, mask, "a photo of a red cube.", (RegionCaption("red cube", "red", "block", 9),)))
    return items


def _hand_corpus(folder: Path, shards: int = 2) -> list[list[CorpusItem]]:
    """A corpus of ``shards`` shards of 3 items written with the format API alone."""
    written = [_items(3, seed=i) for i in range(shards)]
    entries = tuple(write_shard(folder, i, items) for i, items in enumerate(written))
    manifest = CorpusManifest(
        format=CORPUS_FORMAT, version=CORPUS_VERSION, seed=0, n=3 * shards, image_size=8, exclude_split=None,
        shard_size=3, excluded_words=(), colours={"red": (255, 0, 0)}, kinds=("block",), generator={},
        shards=entries,
    )  # fmt: skip
    (folder / MANIFEST).write_text(manifest.to_json())
    return written


def test_format_round_trip(tmp_path: Path) -> None:
    written = _hand_corpus(tmp_path)
    reader = CorpusReader(tmp_path)
    assert len(reader) == 6 and reader.shard_count == 2 and reader.complete
    for index, items in enumerate(written):
        read = reader.read_shard(index)
        for mine, theirs in zip(items, read, strict=True):
            assert np.array_equal(mine.image, theirs.image) and np.array_equal(mine.mask, theirs.mask)
            assert (mine.caption, mine.objects) == (theirs.caption, theirs.objects)
    assert reader.concepts() == ("block", "red")


def test_same_items_same_bytes(tmp_path: Path) -> None:
    first = write_shard(tmp_path / "a", 0, _items(2))
    second = write_shard(tmp_path / "b", 0, _items(2))
    assert first == second
    for a, b in zip(shard_paths(tmp_path / "a", 0), shard_paths(tmp_path / "b", 0), strict=True):
        assert a.read_bytes() == b.read_bytes()


def test_tampered_shard_is_refused(tmp_path: Path) -> None:
    _hand_corpus(tmp_path)
    jsonl = shard_paths(tmp_path, 1)[1]
    jsonl.write_text(jsonl.read_text().replace("red cube", "blue cube"))
    reader = CorpusReader(tmp_path)
    reader.read_shard(0)
    with pytest.raises(DataError, match="does not match its checksum"):
        reader.read_shard(1)


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda m: m.update(version=2), "version 2"),
        (lambda m: m.update(format="other"), "not a progport clip corpus"),
        (lambda m: m.update(extra=1), "invalid manifest at extra"),
        (lambda m: m.update(n="many"), "invalid manifest at n"),
    ],
)
def test_bad_manifest_is_refused(tmp_path: Path, edit: object, needle: str) -> None:
    _hand_corpus(tmp_path)
    manifest = json.loads((tmp_path / MANIFEST).read_text())
    edit(manifest)  # type: ignore[operator]
    (tmp_path / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(DataError, match=needle):
        CorpusReader(tmp_path)


def test_missing_manifest_or_shard_is_refused(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"no manifest\.json"):
        CorpusReader(tmp_path)
    _hand_corpus(tmp_path)
    shard_paths(tmp_path, 0)[0].unlink()
    with pytest.raises(DataError, match=r"00000\.npz is missing"):
        CorpusReader(tmp_path)
