"""Episode seeds per dataset split: disjoint ranges, so a seed names its split.

As in CLIPort, train seeds are even from 0, val seeds odd from 1 to 9999 and test seeds odd from
10001; progport bounds test at 19999 and adds ``heldout`` (train words on unseen scenes) odd from
20001. Each attempt (successful or not) advances the seed by 2.

| split   | seeds              | attempts  | vocabulary (``progport.core.vocabulary``) |
|---------|--------------------|-----------|-------------------------------------------|
| train   | 0, 2, 4, ...       | unbounded | train (seen words)                        |
| val     | 1, 3, ..., 9999    | 5000      | test (unseen words), for selection        |
| test    | 10001, ..., 19999  | 5000      | test (unseen words), for reporting        |
| heldout | 20001, 20003, ...  | unbounded | train (seen words), never a demonstration |

Every seed belongs to exactly one split (``seed_split``). A run's episodes are ``episode_seeds``:
the split's first seeds, or ``count`` seeds from a chosen first seed of that split, 2 apart.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Final

from progport.core.limits import MAX_EPISODES
from progport.errors import ConfigError


@dataclass(frozen=True)
class SeedRange:
    """Seeds ``start``, ``start + 2``, ... below ``stop`` (None: unbounded)."""

    start: int
    stop: int | None = None

    @property
    def capacity(self) -> int | None:
        """How many seeds (attempts) the range has; None when unbounded."""
        return None if self.stop is None else (self.stop - self.start + 1) // 2

    def __contains__(self, seed: object) -> bool:
        return (
            isinstance(seed, int)
            and seed >= self.start
            and (self.stop is None or seed < self.stop)
            and (seed - self.start) % 2 == 0
        )

    def describe(self) -> str:
        """E.g. ``odd 10001..19999`` or ``even from 0``."""
        parity = "even" if self.start % 2 == 0 else "odd"
        if self.stop is None:
            return f"{parity} from {self.start}"
        return f"{parity} {self.start}..{self.start + 2 * (self.capacity or 1) - 2}"


SEED_RANGES: Final[dict[str, SeedRange]] = {
    "train": SeedRange(0),
    "val": SeedRange(1, 10001),
    "test": SeedRange(10001, 20001),
    "heldout": SeedRange(20001),
}
SEED_START: Final[dict[str, int]] = {split: r.start for split, r in SEED_RANGES.items()}
VAL_LIMIT: Final = 10001  # val seeds 1, 3, ..., 9999 (5000 attempts at most)
TEST_LIMIT: Final = 20001  # test seeds 10001, ..., 19999 (5000 attempts at most)


def _range(split: str) -> SeedRange:
    if split not in SEED_RANGES:
        raise ConfigError(f"unknown split {split!r} (valid: {', '.join(SEED_RANGES)})")
    return SEED_RANGES[split]


def split_capacity(split: str) -> int | None:
    """How many attempts ``split`` has seeds for (None: unbounded)."""
    return _range(split).capacity


def split_seed(split: str, attempt: int) -> int:
    """The seed of attempt number ``attempt`` (0-based) of ``split``."""
    seeds = _range(split)
    if attempt < 0:
        raise ConfigError(f"attempt number {attempt} is negative")
    seed = seeds.start + 2 * attempt
    if seeds.stop is not None and seed >= seeds.stop:
        raise ConfigError(
            f"{split} split has only {seeds.capacity} seeds; attempt {attempt} would reach the "
            f"{seed_split(seed)} seeds"
        )
    return seed


def split_seeds(split: str, start: int = 0) -> Iterator[int]:
    """Seeds of ``split`` from attempt ``start`` on."""
    attempt = start
    while True:
        yield split_seed(split, attempt)
        attempt += 1


def seed_split(seed: int) -> str:
    """The split a seed belongs to (inverse of ``split_seed``; every seed >= 0 has one)."""
    if seed < 0:
        raise ConfigError(f"seed {seed} is negative")
    for split, seeds in SEED_RANGES.items():
        if seed in seeds:
            return split
    raise AssertionError(f"seed {seed} is in no split")  # the ranges cover every seed >= 0


def episode_seeds(split: str, count: int, first: int | None = None, flag: str = "--seed") -> list[int]:
    """The seeds of a run of ``count`` episodes on ``split``: from ``first`` (a seed of that split) on,
    2 apart, else the split's first ``count`` seeds; every one must be a seed of ``split``."""
    seeds = _range(split)
    if count > MAX_EPISODES:  # refused before the list is built (a huge count would exhaust memory)
        raise ConfigError(f"{count} episodes are more than the {MAX_EPISODES} one run may have")
    if first is None:
        return [split_seed(split, i) for i in range(count)]
    if first not in seeds:
        raise ConfigError(
            f"{flag} {first} is not a {split} seed ({split} seeds: {seeds.describe()}; "
            f"{first} is a {seed_split(first) if first >= 0 else 'negative'} seed)"
        )
    last = first + 2 * (count - 1)
    if last not in seeds:
        raise ConfigError(
            f"{flag} {first} with {count} episodes reaches seed {last}, past the {split} seeds "
            f"({seeds.describe()})"
        )
    return [first + 2 * i for i in range(count)]


def seed_span(seeds: list[int]) -> dict[str, object]:
    """A JSON description of the seeds a run used: split, first, last, count (provenance, results)."""
    if not seeds:
        return {"split": None, "first": None, "last": None, "count": 0}
    splits = sorted({seed_split(s) for s in seeds})
    return {
        "split": splits[0] if len(splits) == 1 else splits,
        "first": min(seeds),
        "last": max(seeds),
        "count": len(seeds),
    }
