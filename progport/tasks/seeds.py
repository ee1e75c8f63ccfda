"""Episode seeds per dataset split, as in CLIPort: train even from 0, val odd from 1, test odd from 10001.

Each attempt (successful or not) advances the seed by 2. Val seeds stay below 10001 so the three
splits never share a seed.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Final

from progport.errors import ConfigError

SEED_START: Final[dict[str, int]] = {"train": 0, "val": 1, "test": 10001}
VAL_LIMIT: Final = 10001  # val seeds 1, 3, ..., 9999 (5000 attempts at most)


def split_seed(split: str, attempt: int) -> int:
    """The seed of attempt number ``attempt`` (0-based) of ``split``."""
    if split not in SEED_START:
        raise ConfigError(f"unknown split {split!r} (valid: {', '.join(SEED_START)})")
    if attempt < 0:
        raise ConfigError(f"attempt number {attempt} is negative")
    seed = SEED_START[split] + 2 * attempt
    if split == "val" and seed >= VAL_LIMIT:
        raise ConfigError(
            f"val split has only {(VAL_LIMIT - 1) // 2} seeds; attempt {attempt} would reach the test seeds"
        )
    return seed


def split_seeds(split: str, start: int = 0) -> Iterator[int]:
    """Seeds of ``split`` from attempt ``start`` on."""
    attempt = start
    while True:
        yield split_seed(split, attempt)
        attempt += 1


def seed_split(seed: int) -> str:
    """The split a seed belongs to (inverse of ``split_seed``)."""
    if seed < 0:
        raise ConfigError(f"seed {seed} is negative")
    if seed % 2 == 0:
        return "train"
    return "test" if seed >= SEED_START["test"] else "val"
