"""The action-backend interface: observation + grounding maps + constants -> an SE(2) action.

Inputs are what the paper's ``goal``/``do`` modules receive: the top-down observation, the soft
masks of the object to move and of the place target, and the program's action and relation
constants (never the raw sentence), so one module can serve every task.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from progport.backends.options import validated_options
from progport.core.records import Action, Observation
from progport.dsl.executor import PlanStep
from progport.registry import Registry

# The relations of the benchmark tasks' goals: "in"/"into" a container, "to" a zone or stand, "from" one
# end to another (align-rope); "on" is read as "in" by the lexicon but kept for programs written by hand.
BENCHMARK_GOAL_RELATIONS: frozenset[str] = frozenset({"in", "into", "on", "to", "from"})


@dataclass(frozen=True)
class ActionRequest:
    """What an action module sees for one ``do(goal(pick, place, relation), action)``."""

    obs: Observation
    pick_mask: np.ndarray  # (H, W) float32 in [0, 1]
    place_mask: np.ndarray  # (H, W) float32 in [0, 1]
    action: str  # e.g. "pack", "push", "put", "move", "align"
    relation: str  # e.g. "in", "to"

    @classmethod
    def for_step(cls, obs: Observation, step: PlanStep) -> ActionRequest:
        """The request for one plan step on the current observation."""
        goal = step.goal
        return cls(obs, goal.pick.mask, goal.place.mask, step.action, goal.relation)

    @classmethod
    def sentence_only(cls, obs: Observation) -> ActionRequest:
        """The request of a policy without a program: uniform maps, no constants (the instruction is in ``obs``)."""
        uniform = np.ones(obs.height.shape, dtype=np.float32)
        return cls(obs, uniform, uniform, "", "")


@dataclass(frozen=True)
class ActionResult:
    """The chosen action and the score maps it was chosen from (for pictures)."""

    action: Action
    pick_scores: np.ndarray  # (H, W)
    place_scores: np.ndarray  # (H, W) or (rotations, H, W)


class ActionBackend(ABC):
    """Turns an ``ActionRequest`` into an ``ActionResult``."""

    name: ClassVar[str] = ""
    # True: a monolithic policy that reads ``obs.instruction`` itself; the pipeline then neither parses
    # nor grounds (``progport.pipeline.rollout.policy.SentencePolicy``) and no grounding is configured.
    reads_instruction: ClassVar[bool] = False
    label: ClassVar[str] = ""  # how results tables name the method this backend stands for
    # model fields the backend sets itself, which ``progport train --model`` may not change
    fixed_settings: ClassVar[tuple[str, ...]] = ()
    # the checkpoint (file or run folder) the module acts with, so a run can say which; None: no weights
    checkpoint: Path | None = None

    @classmethod
    def standin_checkpoint(cls, grounding: str) -> Path | None:
        """The checkpoint this backend ships for ``grounding`` on the builtin CLIP stand-in, the one val
        chose for that grounding's maps (issue 31); None: the backend's own default applies."""
        return None

    @property
    def goal_relations(self) -> frozenset[str]:
        """The ``goal`` relations this module can carry out (the ones the benchmark's goals use).

        The parser also reads goals such as "to the left of X" (``left``); a module asked for a relation
        outside this set would silently place the object on X, so the policy refuses the step instead.
        """
        return BENCHMARK_GOAL_RELATIONS

    @abstractmethod
    def act(self, request: ActionRequest) -> ActionResult:
        """Choose pick/place (or push start/end) poses for the request."""


ACTION: Registry[type[ActionBackend]] = Registry("action backend", "progport.action")


def create_action(name: str, options: Mapping[str, Any] | None = None) -> ActionBackend:
    """Instantiate the action backend registered as ``name`` with its validated options (``Options``)."""
    cls = ACTION.get(name)
    return cls(validated_options(cls, f"action backend {name!r}", options))  # type: ignore[call-arg]
