"""progport: natural-language manipulation instructions -> typed programs -> robot actions (ProgramPort)."""

__version__ = "0.1.0"

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for type checkers only: at run time ``__getattr__`` imports them on first use
    from progport.pipeline.api import Abstained, Confidence, Decision, NothingMatches, Policy, Pose
    from progport.pipeline.rollout.policy import InstructionNotUnderstood

# The public Python API (docs/real-robot.md), loaded on first use so that ``import progport`` (and
# ``progport parse``) stays free of torch and the backends.
_PUBLIC = {"Policy", "Decision", "Pose", "Confidence", "Abstained", "NothingMatches"}
_ROLLOUT = {"InstructionNotUnderstood"}  # raised by the policy itself (progport.pipeline.rollout.policy)
__all__ = [
    "Abstained", "Confidence", "Decision", "InstructionNotUnderstood", "NothingMatches", "Policy", "Pose", "__version__",
]  # fmt: skip


def __getattr__(name: str) -> object:
    """``progport.Policy`` and friends from ``progport.pipeline.api`` (``InstructionNotUnderstood`` from the
    rollout policy), imported on first access."""
    if name in _PUBLIC:
        from progport.pipeline import api

        return getattr(api, name)
    if name in _ROLLOUT:
        from progport.pipeline.rollout import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'progport' has no attribute {name!r}")
