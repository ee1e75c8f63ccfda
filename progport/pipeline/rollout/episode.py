"""Run episodes with a ``Policy`` (ProgramPort: parse each instruction, execute, act), stepping the env.

The same instruction may stay current for several steps (put the blocks in the bowls): the program is
re-executed on every new observation, so ``goal`` sees what is already done; for
``action_concat`` plans the k-th step of an unchanged instruction runs the k-th plan step.
``run_episodes`` is the one episode loop of ``progport run`` and ``progport eval``. It reads the env's
records (``TabletopEnv.begin``/``act``), never its Gymnasium dicts.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from progport.core.records import Observation
from progport.errors import ProgportError
from progport.io.atomic import inside
from progport.pipeline.rollout.policy import ActionFailure, Decision, InstructionNotUnderstood, Policy
from progport.tasks.env import TabletopEnv

SUCCESS = 0.99  # an episode with at least this total reward is a success (as the demos count them)


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome of one episode: total reward in [0, 1] and what went wrong, if anything."""

    task: str
    split: str
    seed: int
    reward: float
    steps: int
    parse_failures: int = 0
    execution_failures: int = 0  # grounding and action failures (the action ones also counted below)
    errors: tuple[str, ...] = field(default_factory=tuple)
    action_failures: int = 0  # steps whose action failed or was invalid

    @property
    def failure(self) -> str | None:
        """Why the episode did not succeed: "parse", "grounding", "action" (its step failed, or an
        action was invalid) or "incomplete" (it ran out of steps); None when it succeeded."""
        if self.parse_failures:
            return "parse"
        if self.execution_failures > self.action_failures:
            return "grounding"
        if self.action_failures:
            return "action"
        return None if self.reward >= SUCCESS else "incomplete"


def run_episode(env: TabletopEnv, policy: Policy, seed: int, viz_dir: Path | None = None) -> EpisodeResult:
    """Play the episode of ``seed`` (``env`` must be privileged: privileged groundings read it)."""
    state = env.begin(seed)
    total, steps, parse_failures, exec_failures, action_failures = 0.0, 0, 0, 0, 0
    errors: list[str] = []
    previous, repeat = "", 0
    for step in range(env.max_steps):
        obs = state.observation
        privileged = state.privileged if env.config.privileged else None  # as a privileged env shows it
        repeat = repeat + 1 if obs.instruction == previous else 0
        previous = obs.instruction
        path = inside(viz_dir, f"{env.task.id}-seed{seed}-step{step:02d}.png") if viz_dir else None
        try:
            decision = policy.decide(obs, privileged, repeat)
        except ProgportError as err:  # a parse or execution failure ends the episode
            parse_failures += int(isinstance(err, InstructionNotUnderstood))
            exec_failures += int(not isinstance(err, InstructionNotUnderstood))
            action_failures += int(isinstance(err, ActionFailure))
            errors.append(f"step {step}: {err}")
            if path is not None:  # the step that failed is the one a user wants to look at
                _write_figure(path, obs, f"{obs.instruction}\nfailed: {err}", failure=err)
            break
        if path is not None:
            _write_figure(path, obs, "", decision)
        state = env.act(decision.result.action)
        total += state.reward
        steps += 1
        if state.invalid_action is not None:
            errors.append(f"step {step}: invalid action: {state.invalid_action}")
            action_failures += 1
        if state.terminated or state.truncated:
            break
    return EpisodeResult(
        env.task.id,
        env.config.split_name,
        seed,
        float(min(max(total, 0.0), 1.0)),
        steps,
        parse_failures,
        exec_failures,
        tuple(errors),
        action_failures,
    )


def _write_figure(
    path: Path, obs: Observation, title: str, decision: Decision | None = None, failure: Exception | None = None
) -> None:
    """The step's picture: with its ``decision`` (program, masks, action); for a ``failure`` where nothing
    matched, the masks computed before the failing step; else the scene alone."""
    from progport.dsl.executor import NothingMatches
    from progport.pipeline.viz.step_figure import write_step_figure

    if decision is None:
        trace = failure.trace if isinstance(failure, NothingMatches) else None
        write_step_figure(path, obs, "", trace, None, title)
        return
    write_step_figure(path, obs, decision.program_text, decision.trace, decision.result, title)


def run_episodes(
    env: TabletopEnv,
    policy: Policy,
    seeds: Sequence[int],
    viz_dir: Path | None = None,
    on_result: Callable[[EpisodeResult], None] | None = None,
) -> list[EpisodeResult]:
    """Every episode of ``seeds`` in order; ``on_result`` sees each result as it finishes (progress bars)."""
    results = []
    for seed in seeds:
        result = run_episode(env, policy, seed, viz_dir)
        results.append(result)
        if on_result is not None:
            on_result(result)
    return results


def score(results: Sequence[EpisodeResult]) -> float:
    """Mean episode reward in percent (the paper's score)."""
    return 100.0 * sum(r.reward for r in results) / len(results) if results else 0.0
