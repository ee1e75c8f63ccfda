"""A ``RunConfig`` made real: the parser, the grounding, the action module and the env it names."""

from __future__ import annotations

from progport.backends.action.base import ACTION, ActionBackend, create_action
from progport.backends.grounding.base import create_grounding
from progport.ccg import Parser, load_lexicon
from progport.dsl.executor import ProgramExecutor
from progport.pipeline.config import RunConfig
from progport.pipeline.rollout.parsing import InstructionCache
from progport.pipeline.rollout.policy import Policy, ProgramPolicy, SentencePolicy
from progport.tasks.env import TabletopEnv


def build_policy(config: RunConfig, action: ActionBackend | None = None) -> Policy:
    """The policy of ``config`` (``action``: an action module already built, e.g. by ``eval``).

    An action backend that reads the instruction itself (``cliport``) is the whole policy; any other
    sits behind the parser and the program executor of the configured grounding.
    """
    if action is None:
        action = create_action(config.action.name, config.action.options)
    if ACTION.get(config.action.name).reads_instruction:
        return SentencePolicy(action)
    if config.grounding is None:
        raise ValueError(f"action backend {config.action.name!r} needs a grounding section")
    grounding = create_grounding(config.grounding.name, config.grounding.options)
    parses = InstructionCache(Parser(load_lexicon(config.parser.lexicon)))
    return ProgramPolicy(parses, ProgramExecutor(grounding), action)


def build_env(config: RunConfig, task: str | None = None) -> TabletopEnv:
    """The privileged env of ``config`` (``task`` overrides the section's task)."""
    if config.env is None:
        raise ValueError("this run configuration has no env section")
    env = config.env
    return TabletopEnv(
        task or env.task,
        split=env.split,
        renderer=env.renderer,
        cache_dir=str(env.cache_dir) if env.cache_dir is not None else None,
        privileged=True,
    )
