"""Dataset seeds per split: CLIPort's scheme, disjoint across splits."""

from __future__ import annotations

import itertools

import pytest

from progport.errors import ConfigError
from progport.tasks.seeds import VAL_LIMIT, seed_split, split_seed, split_seeds


def test_first_seeds_follow_cliport() -> None:
    assert list(itertools.islice(split_seeds("train"), 3)) == [0, 2, 4]
    assert list(itertools.islice(split_seeds("val"), 3)) == [1, 3, 5]
    assert list(itertools.islice(split_seeds("test"), 3)) == [10001, 10003, 10005]


def test_splits_are_disjoint_and_invertible() -> None:
    seen: dict[int, str] = {}
    for split, count in (("train", 6000), ("val", (VAL_LIMIT - 1) // 2), ("test", 6000)):
        for k in range(count):
            seed = split_seed(split, k)
            assert seed not in seen, f"seed {seed} of {split} also belongs to {seen.get(seed)}"
            seen[seed] = split
            assert seed_split(seed) == split


def test_val_cannot_run_into_test_seeds() -> None:
    with pytest.raises(ConfigError, match="val split has only"):
        split_seed("val", (VAL_LIMIT - 1) // 2)


def test_bad_split_and_attempt() -> None:
    with pytest.raises(ConfigError, match="unknown split 'dev'"):
        split_seed("dev", 0)
    with pytest.raises(ConfigError, match="negative"):
        split_seed("train", -1)
