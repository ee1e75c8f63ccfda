"""Upper bounds on sizes and counts, derived from the machine progport is sized for (24 GB, 2 cores).

A setting that passes these still has to fit: the model configs estimate the memory a training step
needs from their settings (``TransporterConfig.training_bytes``, ``NetConfig.training_bytes``) and
refuse, before anything is allocated, a configuration over ``MEMORY_BUDGET``. docs/limits.md lists
every bound and where it comes from.
"""

from __future__ import annotations

from typing import Final

GIB: Final = 1 << 30
# 24 GB of memory less what the interpreter, torch, the simulator and the data of a run hold besides the
# network's training step (about 3 GB measured on the paper profile).
MEMORY_BUDGET: Final = 20 * GIB

MAX_EPISODES: Final = 100_000  # episodes of one run or evaluation cell (the val/test splits hold 5000)
MAX_DEMOS: Final = 100_000  # demonstrations per task (the paper trains on at most 1000)
MAX_ITERATIONS: Final = 10_000_000  # training iterations (the paper's profile: 200k)
MAX_BATCH: Final = 1024  # samples per training step (the memory estimate bounds it further)
MAX_WORKERS: Final = 256  # processes of one executor (a 2-core machine gains nothing past a few)
MAX_THREADS: Final = 256  # torch CPU threads (100000 exhausted memory in thread stacks)
MAX_SEED: Final = 2**32 - 1  # numpy and torch seeds


def memory_problem(
    needed: int, what: str, budget: int = MEMORY_BUDGET, holder: str = "a 24 GB machine"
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
    needed: int, what: str, budget: int = MEMORY_BUDGET, holder: str = "a 24 GB machine"
) -> None:
    """``memory_problem`` as a ``ValueError`` (inside a pydantic validator: an error naming the config)."""
    problem = memory_problem(needed, what, budget, holder)
    if problem is not None:
        raise ValueError(problem)
