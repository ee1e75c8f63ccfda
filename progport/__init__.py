"""progport: natural-language manipulation instructions -> typed programs -> robot actions (ProgramPort)."""

__version__ = "0.1.0"

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for type checkers only: at run time ``__getattr__`` imports them on first use
    from progport.pipeline.api import Abstained, Confidence, Decision, NothingMatches, Policy, Pose

# The public Python API (docs/real-robot.md), loaded on first use so that ``import progport`` (and
# ``progport parse``) stays free of torch and the backends.
_PUBLIC = {"Policy", "Decision", "Pose", "Confidence", "Abstained", "NothingMatches"}
__all__ = ["Abstained", "Confidence", "Decision", "NothingMatches", "Policy", "Pose", "__version__"]


def __getattr__(name: str) -> object:
    """``progport.Policy`` and friends from ``progport.pipeline.api``, imported on first access."""
    if name in _PUBLIC:
        from progport.pipeline import api

        return getattr(api, name)
    raise AttributeError(f"module 'progport' has no attribute {name!r}")
