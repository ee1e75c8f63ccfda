"""Run one episode with the program executor: parse each instruction, execute, act, step the env.

The same instruction may stay current for several steps (put the blocks in the bowls): the program is
re-executed on every new observation, so ``goal`` sees what is already done; for
``action_concat`` plans the k-th step of an unchanged instruction runs the k-th plan step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from progport.ccg.parser import Parser
from progport.ccg.results import ParseResult
from progport.dsl.executor import ExecutionError, Plan, ProgramExecutor
from progport.dsl.printer import format_program
from progport.errors import ProgportError
from progport.io.atomic import inside
from progport.tasks.env import TabletopEnv

StepHook = Callable[[int, str], None]


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode: total reward in [0, 1] and what went wrong, if anything."""

    task: str
    split: str
    seed: int
    reward: float
    steps: int
    parse_failures: int = 0
    execution_failures: int = 0
    errors: tuple[str, ...] = field(default_factory=tuple)


class InstructionCache:
    """Parses each distinct instruction once (episodes repeat their instructions)."""

    def __init__(self, parser: Parser) -> None:
        self.parser = parser
        self._results: dict[str, ParseResult] = {}

    def parse(self, text: str) -> ParseResult:
        if text not in self._results:
            self._results[text] = self.parser.parse(text)
        return self._results[text]


def run_episode(
    env: TabletopEnv,
    parses: InstructionCache,
    executor: ProgramExecutor,
    seed: int,
    viz_dir: Path | None = None,
) -> EpisodeResult:
    """Play the episode of ``seed`` with the executor; stop on a parse or execution failure."""
    obs, info = env.reset(seed=seed)
    total, steps, parse_failures, exec_failures = 0.0, 0, 0, 0
    errors: list[str] = []
    previous, repeat = "", 0
    max_steps = int(info["max_steps"])
    for step in range(max_steps):
        repeat = repeat + 1 if obs.instruction == previous else 0
        previous = obs.instruction
        parsed = parses.parse(obs.instruction)
        if parsed.program is None:
            parse_failures += 1
            errors.append(f"step {step}: cannot parse {obs.instruction!r}: {_failure_text(parsed)}")
            break
        try:
            execution = executor.execute(parsed.program, obs)
            assert isinstance(execution.value, Plan)
            result = executor.act(execution.value, obs, repeat)
        except (ExecutionError, ProgportError) as err:
            exec_failures += 1
            errors.append(f"step {step}: {err}")
            break
        if viz_dir is not None:
            from progport.viz.step_figure import write_step_figure

            path = inside(viz_dir, f"{env.task.id}-seed{seed}-step{step:02d}.png")
            write_step_figure(path, obs, format_program(parsed.program), execution.trace, result)
        obs, reward, terminated, truncated, info = env.step(result.action)
        total += reward
        steps += 1
        if "invalid_action" in info:
            errors.append(f"step {step}: invalid action: {info['invalid_action']}")
        if terminated or truncated:
            break
    return EpisodeResult(
        env.task.id,
        env.config.split,
        seed,
        float(min(max(total, 0.0), 1.0)),
        steps,
        parse_failures,
        exec_failures,
        tuple(errors),
    )


def _failure_text(parsed: ParseResult) -> str:
    return parsed.failure.message if parsed.failure is not None else "no reading"
