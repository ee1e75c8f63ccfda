"""Fixtures of the pipeline tests: small clip corpora written with the corpus format API alone."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from progport.pipeline.clip.corpus_format import (
    CORPUS_FORMAT,
    CORPUS_VERSION,
    MANIFEST,
    CorpusItem,
    CorpusManifest,
    RegionCaption,
    write_shard,
)

ItemsMaker = Callable[..., list[CorpusItem]]
CorpusMaker = Callable[..., list[list[CorpusItem]]]


def _items(count: int, seed: int = 0, side: int = 8) -> list[CorpusItem]:
    """``count`` random ``side`` x ``side`` items with one 3 x 3 red cube each."""
    rng = np.random.default_rng(seed)
    items = []
    for _ in range(count):
        mask = np.zeros((side, side), np.uint8)
        mask[1:4, 2:5] = 1
        image = rng.integers(0, 256, (side, side, 3), dtype=np.uint8)
        items.append(
            CorpusItem(image, mask, "a photo of a red cube.", (RegionCaption("red cube", "red", "block", 9),))
        )
    return items


def _hand_corpus(folder: Path, shards: int = 2, per_shard: int = 3, side: int = 8) -> list[list[CorpusItem]]:
    """A complete corpus in ``folder`` of ``shards`` shards of ``per_shard`` items (shard i: seed i);
    returns the items written, shard by shard."""
    written = [_items(per_shard, seed=i, side=side) for i in range(shards)]
    entries = tuple(write_shard(folder, i, items) for i, items in enumerate(written))
    manifest = CorpusManifest(
        format=CORPUS_FORMAT, version=CORPUS_VERSION, seed=0, n=per_shard * shards, image_size=side,
        exclude_split=None, shard_size=per_shard, excluded_words=(), colours={"red": (255, 0, 0)},
        kinds=("block",), generator={}, shards=entries,
    )  # fmt: skip
    (folder / MANIFEST).write_text(manifest.to_json())
    return written


@pytest.fixture
def corpus_items() -> ItemsMaker:
    """``corpus_items(count, seed=0, side=8)``: random items with one object each."""
    return _items


@pytest.fixture
def hand_corpus() -> CorpusMaker:
    """``hand_corpus(folder, shards=2, per_shard=3, side=8)``: a corpus written with the format API alone."""
    return _hand_corpus
