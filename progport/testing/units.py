"""Work units for the work-pool tests (``progport.runners``): they must be importable by pool and Ray workers alike."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from progport.errors import ConfigError


def square(x: int) -> int:
    """``x * x``, a little later for larger ``x`` (so results finish out of order)."""
    time.sleep(0.01 * (x % 3))
    return x * x


def refuse_three(x: int) -> int:
    """``x``, except that 3 is refused with a ConfigError (an error of the unit itself, never retried)."""
    if x == 3:
        raise ConfigError("three is not allowed")
    return x


@dataclass(frozen=True)
class DieOnce:
    """Kills its worker process the first time it sees a unit (marker files in ``folder``), then returns it."""

    folder: Path

    def __call__(self, x: int) -> int:
        marker = self.folder / f"ran-{x}"
        if not marker.exists():
            marker.write_text(str(os.getpid()))
            os._exit(17)  # as a kill -9 or the OOM killer would: no cleanup, no exception
        return x


@dataclass(frozen=True)
class AlwaysDie:
    """Kills its worker every time (the pool must give up after its retries)."""

    def __call__(self, x: int) -> int:
        os._exit(17)


@dataclass(frozen=True)
class DieOn:
    """Kills its worker every time it runs unit ``bad``; any other unit is squared."""

    bad: int

    def __call__(self, x: int) -> int:
        if x == self.bad:
            os._exit(17)
        return square(x)



@dataclass(frozen=True)
class HoldTqdmLock:
    """Makes tqdm's multiprocessing lock in its worker (as sentence-transformers' ``encode`` does: a named
    semaphore the worker's exit handlers unlink), marks ``folder`` with the worker's pid, then sleeps
    the unit's seconds."""

    folder: Path

    def __call__(self, seconds: float) -> float:
        from tqdm import trange

        for _ in trange(1, disable=True):
            pass
        (self.folder / f"lock-{os.getpid()}").touch()
        time.sleep(seconds)
        return seconds
