"""Policies: ProgramPort (parse, execute the program, act on one plan step) and the monolithic baseline.

``ProgramPolicy`` is the paper's method; ``SentencePolicy`` hands the raw observation and the whole
instruction to an action backend that reads sentences itself (``cliport``: no parser, no program).
The same ``decide`` serves simulated episodes (``progport run``/``eval``) and a single real heightmap
(``progport act``), so both give the same action on the same observation.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Protocol

from progport.backends.action.base import ActionBackend, ActionRequest, ActionResult
from progport.ccg.results import ParseFailure as ParserFailure  # not ``ParseFailure`` here: see __getattr__
from progport.ccg.results import ParseResult
from progport.core.records import Observation, Privileged
from progport.dsl.executor import ExecutionError, Plan, ProgramExecutor
from progport.dsl.interpreter import Execution, Trace
from progport.errors import ProgportError
from progport.pipeline.rollout.parsing import InstructionCache


class InstructionNotUnderstood(ExecutionError):
    """The instruction has no reading: the message says why, ``failure`` is the parser's own account.

    ``failure`` is the ``progport.ccg.ParseFailure`` of the parse (None when the parser gave none).
    This exception was ``ParseFailure``, the name of the parser's result; the old name still resolves
    here, with a ``DeprecationWarning`` (``__getattr__`` below).
    """

    def __init__(self, message: str, failure: ParserFailure | None = None) -> None:
        super().__init__(message)
        self.failure = failure

    def __reduce__(self) -> tuple[Any, ...]:
        """Pickled with its ``failure`` (it may cross from a pool worker to the caller)."""
        return type(self), (str(self), self.failure)


def __getattr__(name: str) -> Any:
    """``ParseFailure``, the deprecated name of ``InstructionNotUnderstood``, with a warning."""
    if name == "ParseFailure":
        warnings.warn(
            "progport.pipeline.rollout.policy.ParseFailure is deprecated: catch InstructionNotUnderstood "
            "(progport.InstructionNotUnderstood); ParseFailure is the parser's result (progport.ccg.ParseFailure)",
            DeprecationWarning,
            stacklevel=2,
        )
        return InstructionNotUnderstood
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class ActionFailure(ExecutionError):
    """The action module found no action for the step (the message is the module's own)."""


def _act(action: ActionBackend, request: ActionRequest) -> ActionResult:
    """``action.act(request)``; its ProgportError becomes an ``ActionFailure`` with the same message,
    so an episode can tell a failed action from a failed parse or grounding."""
    try:
        return action.act(request)
    except ActionFailure:
        raise
    except ProgportError as err:
        raise ActionFailure(str(err)) from err


@dataclass(frozen=True)
class Decision:
    """One step's parse, execution (plan and every module's mask) and chosen action.

    A sentence-reading policy has neither a parse nor an execution (both None).
    """

    parsed: ParseResult | None
    execution: Execution | None
    result: ActionResult

    @property
    def program_text(self) -> str:
        return (self.parsed.program_text or "") if self.parsed is not None else ""

    @property
    def trace(self) -> Trace | None:
        """Every module's mask (for pictures); None without a program."""
        return self.execution.trace if self.execution is not None else None


class Policy(Protocol):
    """Observation (+ privileged record for privileged groundings) -> a decision."""

    @property
    def action(self) -> ActionBackend:
        """The action module it acts with (its ``checkpoint`` says which weights)."""
        ...

    def decide(self, obs: Observation, privileged: Privileged | None = None, repeat: int = 0) -> Decision: ...


@dataclass(frozen=True)
class ProgramPolicy:
    """Parser + program executor (grounding) + action module."""

    parses: InstructionCache
    executor: ProgramExecutor
    action: ActionBackend

    def decide(self, obs: Observation, privileged: Privileged | None = None, repeat: int = 0) -> Decision:
        """The action for ``obs``; ``repeat`` = how many steps the instruction has been current (plan step)."""
        parsed = self.parses.parse(obs.instruction)
        if parsed.program is None:
            reason = parsed.failure.message if parsed.failure is not None else "no reading"
            raise InstructionNotUnderstood(f"cannot parse {obs.instruction!r}: {reason}", parsed.failure)
        execution = self.executor.execute(parsed.program, obs, privileged)
        if not isinstance(execution.value, Plan):
            raise ExecutionError(f"{parsed.program_text} does not denote a plan")
        step = execution.value.step(repeat)
        if step.goal.relation not in self.action.goal_relations:
            raise ActionFailure(
                f"the {self.action.name} action module cannot place objects {step.goal.relation!r} of a "
                f"target (it does: {', '.join(sorted(self.action.goal_relations))}); "
                f"{parsed.program_text} was not acted on"
            )
        result = _act(self.action, ActionRequest.for_step(obs, step))
        return Decision(parsed, execution, result)


@dataclass(frozen=True)
class SentencePolicy:
    """A monolithic policy: the action backend reads the observation and its whole instruction.

    Nothing is parsed or grounded and the privileged record is never read; ``repeat`` is not needed
    either (the model sees what is already done in the observation).
    """

    action: ActionBackend

    def decide(self, obs: Observation, privileged: Privileged | None = None, repeat: int = 0) -> Decision:
        """The backend's action for ``obs``."""
        return Decision(None, None, _act(self.action, ActionRequest.sentence_only(obs)))
