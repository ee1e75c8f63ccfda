"""Upper bounds on sizes and counts: the memory of the machine it runs on, and counts sized for a 24 GB, 2-core one.

A setting that passes these still has to fit: the model configs estimate the memory a training step
needs from their settings (``TransporterConfig.training_bytes``, ``NetConfig.training_bytes``) and
refuse, before anything is allocated, a configuration over ``MEMORY_BUDGET``. docs/limits.md lists
every bound and where it comes from.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Final

GIB: Final = 1 << 30
# What the interpreter, torch, the simulator and the data of a run hold besides the network's training
# step (about 3 GB measured on the paper profile), kept out of the budget.
RESERVE: Final = 4 * GIB


def machine_memory() -> int:
    """Bytes of memory this process may use: the physical memory, or a smaller cgroup limit (a container)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not a POSIX system: the machine progport is sized for
        total = 24 * GIB
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        if limit.isdigit():
            total = min(total, int(limit))
    except OSError:
        pass
    return total


# The memory a training step may take on the CPU: this machine's less the reserve (on the 24 GB machine
# progport is sized for, about 19.5 GiB), so a larger machine takes larger settings.
MEMORY_BUDGET: Final = max(GIB, machine_memory() - RESERVE)
MACHINE: Final = f"this machine ({machine_memory() / GIB:.0f} GiB)"

MAX_EPISODES: Final = 100_000  # episodes of one run or evaluation cell (the val/test splits hold 5000)
MAX_DEMOS: Final = 100_000  # demonstrations per task (the paper trains on at most 1000)
MAX_ITERATIONS: Final = 10_000_000  # training iterations (the paper's profile: 200k)
MAX_BATCH: Final = 1024  # samples per training step (the memory estimate bounds it further)
MAX_WORKERS: Final = 256  # processes of one work pool (a 2-core machine gains nothing past a few)
MAX_THREADS: Final = 256  # torch CPU threads (100000 exhausted memory in thread stacks)
MAX_SEED: Final = 2**32 - 1  # numpy and torch seeds
MAX_CORPUS_IMAGES: Final = 10_000_000  # images of one `clip corpus` (pretraining wants 50k-200k)
CORPUS_IMAGE_SIZES: Final = (64, 224)  # `clip corpus --size`: a small CLIP's input sizes
MAX_CORPUS_SHARD: Final = 10_000  # images per corpus shard (a shard is built in memory)


def memory_problem(
    needed: int, what: str, budget: int = MEMORY_BUDGET, holder: str = MACHINE
) -> str | None:
    """Why a ``what`` estimated to need ``needed`` bytes cannot run on ``holder`` (over ``budget``), or
    None."""
    if needed <= budget:
        return None
    return (
        f"{what} needs about {needed / GIB:.1f} GiB, more than the {budget / GIB:.0f} GiB {holder} can "
        "give it (docs/limits.md); choose smaller settings"
    )


def check_memory(
    needed: int, what: str, budget: int = MEMORY_BUDGET, holder: str = MACHINE
) -> None:
    """``memory_problem`` as a ``ValueError`` (inside a pydantic validator: an error naming the config)."""
    problem = memory_problem(needed, what, budget, holder)
    if problem is not None:
        raise ValueError(problem)
