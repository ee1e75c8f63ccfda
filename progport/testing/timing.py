"""CPU time of one piece of work, for tests that bound an algorithm's cost rather than the machine's."""

from __future__ import annotations

import gc
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


def cpu_seconds(work: Callable[[], T]) -> tuple[T, float]:
    """``work()`` and the CPU time of this thread it took, with the process's older objects frozen.

    Other threads' CPU (torch, tokenizers) is not counted, and the collector does not rescan the
    objects that existed before (a worker that imported transformers holds 600k of them, which made
    pure-Python parsing up to 3x slower under the default GC thresholds).
    """
    gc.collect()
    gc.freeze()
    try:
        start = time.thread_time()
        value = work()
        return value, time.thread_time() - start
    finally:
        gc.unfreeze()
