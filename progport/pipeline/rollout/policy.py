"""ProgramPort as a policy: parse the instruction, execute the program, hand one plan step to the action module.

The same ``ProgramPolicy.decide`` serves simulated episodes (``progport run``/``eval``) and a single
real heightmap (``progport act``), so both give the same action on the same observation.
"""

from __future__ import annotations

from dataclasses import dataclass

from progport.backends.action.base import ActionBackend, ActionRequest, ActionResult
from progport.ccg.results import ParseResult
from progport.core.records import Observation, Privileged
from progport.dsl.executor import ExecutionError, Plan, ProgramExecutor
from progport.dsl.interpreter import Execution
from progport.pipeline.rollout.parsing import InstructionCache


class ParseFailure(ExecutionError):
    """The instruction has no reading (the message says why)."""


@dataclass(frozen=True)
class Decision:
    """One step's parse, execution (plan and every module's mask) and chosen action."""

    parsed: ParseResult
    execution: Execution
    result: ActionResult

    @property
    def program_text(self) -> str:
        return self.parsed.program_text or ""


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
            raise ParseFailure(f"cannot parse {obs.instruction!r}: {reason}")
        execution = self.executor.execute(parsed.program, obs, privileged)
        if not isinstance(execution.value, Plan):
            raise ExecutionError(f"{parsed.program_text} does not denote a plan")
        result = self.action.act(ActionRequest.for_step(obs, execution.value.step(repeat)))
        return Decision(parsed, execution, result)
