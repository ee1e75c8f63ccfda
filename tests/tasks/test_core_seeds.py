"""Dataset seeds per split: CLIPort's scheme plus heldout, disjoint across splits, every seed in one."""

from __future__ import annotations

import itertools

import pytest

from progport.core.vocabulary import SPLITS, colors_for
from progport.errors import ConfigError
from progport.tasks.seeds import (
    SEED_RANGES,
    TEST_LIMIT,
    VAL_LIMIT,
    episode_seeds,
    seed_span,
    seed_split,
    split_capacity,
    split_seed,
    split_seeds,
)


def test_first_seeds_follow_cliport() -> None:
    assert list(itertools.islice(split_seeds("train"), 3)) == [0, 2, 4]
    assert list(itertools.islice(split_seeds("val"), 3)) == [1, 3, 5]
    assert list(itertools.islice(split_seeds("test"), 3)) == [10001, 10003, 10005]
    assert list(itertools.islice(split_seeds("heldout"), 3)) == [20001, 20003, 20005]


def test_splits_are_disjoint_and_invertible() -> None:
    seen: dict[int, str] = {}
    for split, count in (("train", 6000), ("val", 5000), ("test", 5000), ("heldout", 6000)):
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


def test_test_cannot_run_into_heldout_seeds() -> None:
    assert split_seed("test", 4999) == TEST_LIMIT - 2
    with pytest.raises(ConfigError, match="test split has only 5000 seeds; attempt 5000 would reach the heldout"):
        split_seed("test", 5000)
    assert (split_capacity("val"), split_capacity("test"), split_capacity("train"), split_capacity("heldout")) == (
        5000, 5000, None, None
    )
    assert SEED_RANGES["test"].start == VAL_LIMIT and SEED_RANGES["heldout"].start == TEST_LIMIT


def test_every_seed_maps_to_its_split() -> None:
    """seed_split is total on seeds >= 0 and inverts split_seed on every split (issue 28)."""
    assert set(SEED_RANGES) == set(SPLITS)
    for seed in range(0, 40_000):
        split = seed_split(seed)
        assert seed in SEED_RANGES[split]
        assert split_seed(split, (seed - SEED_RANGES[split].start) // 2) == seed
    with pytest.raises(ConfigError, match="negative"):
        seed_split(-1)


def test_val_draws_the_test_words_and_heldout_the_train_words() -> None:
    """CLIPort: ``TRAIN_COLORS if mode == 'train' else EVAL_COLORS``; heldout is progport's seen split."""
    assert colors_for("val") == colors_for("test") != colors_for("train") == colors_for("heldout")


def test_episode_seeds_from_a_first_seed_of_the_split() -> None:
    assert episode_seeds("test", 3) == [10001, 10003, 10005]  # the default: the split's first seeds
    assert episode_seeds("val", 2, 101) == [101, 103]
    assert episode_seeds("test", 2, 10201) == [10201, 10203]
    with pytest.raises(ConfigError, match=r"--seed 5 is not a test seed \(test seeds: odd 10001..19999; 5 is a val seed\)"):
        episode_seeds("test", 2, 5)
    with pytest.raises(ConfigError, match="--seed 10002 is not a test seed"):
        episode_seeds("test", 2, 10002)
    with pytest.raises(ConfigError, match="reaches seed 10001, past the val seeds"):
        episode_seeds("val", 2, 9999)
    assert seed_span([10201, 10203]) == {"split": "test", "first": 10201, "last": 10203, "count": 2}
