"""Executes programs on observations: grounding masks per module, goals, and plans for an action backend.

Semantics (issue 4): ``scene()`` is every object pixel; ``filter(x, c)`` is the elementwise min of x
and the grounding of c, except for spatial words, which select among the instances of x;
``obj_union`` is the elementwise max; ``relate`` keeps instances of x on side rel of y; ``goal`` pairs
the object to move with its target (dropping instances already ``in`` the target); ``do`` binds
goals to an action constant; ``action_concat`` runs plans in sequence. The action backend is called
per plan step on the current observation (``act``), so a sequential plan sees the scene it changed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import ndimage

from progport.backends.action.base import ActionBackend, ActionRequest, ActionResult
from progport.backends.grounding.base import GroundingBackend
from progport.dsl import spatial
from progport.dsl.interpreter import Execution, Interpreter, OpTable, Trace
from progport.dsl.objects import THRESHOLD, ObjectSet
from progport.dsl.printer import format_program
from progport.dsl.program import Call
from progport.errors import ProgportError
from progport.tasks.records import Observation

IN_RELATIONS = frozenset({"in", "into"})
INSIDE_FRACTION = 0.6


class ExecutionError(ProgportError):
    """A program could not be executed; the message names the node (program text and path)."""


class EmptyGroundingError(ProgportError):
    """A module produced an empty mask (the executor adds which node it was)."""


@dataclass(frozen=True)
class GoalValue:
    """``goal(x, y, rel)``: what to move (pick mask), where (place mask) and how they relate."""

    pick: ObjectSet
    place: ObjectSet
    relation: str


@dataclass(frozen=True)
class PlanStep:
    """One action-module call: a goal and the action constant that realises it."""

    goal: GoalValue
    action: str


@dataclass(frozen=True)
class Plan:
    """A sequence of steps (``action_concat`` concatenates them)."""

    steps: tuple[PlanStep, ...]


@dataclass(frozen=True)
class Context:
    """What every op implementation sees: the observation and the grounding backend."""

    obs: Observation
    grounding: GroundingBackend


def _scene(ctx: Context) -> ObjectSet:
    segm = ctx.obs.segm
    if segm is not None and (segm > 0).any():
        return ObjectSet((segm > 0).astype(np.float32))
    return ObjectSet(np.ones(ctx.obs.height.shape, dtype=np.float32))  # uniform, as in the paper


def _filter(ctx: Context, objects: ObjectSet, concept: str) -> ObjectSet:
    if spatial.is_spatial(concept):
        result = spatial.select(objects, concept)
    else:
        grounded = np.clip(ctx.grounding.ground(ctx.obs, concept), 0.0, 1.0).astype(np.float32)
        result = ObjectSet(np.minimum(objects.mask, grounded))
    if result.empty:
        raise EmptyGroundingError(f"nothing in the scene matches {concept!r}")
    return result


def _relate(ctx: Context, objects: ObjectSet, reference: ObjectSet, relation: str) -> ObjectSet:
    result = spatial.relate(objects, reference, relation)
    if result.empty:
        raise EmptyGroundingError(f"no object is {relation!r} of the reference")
    return result


def _union(ctx: Context, a: ObjectSet, b: ObjectSet) -> ObjectSet:
    return ObjectSet(np.maximum(a.mask, b.mask))


def outstanding(pick: ObjectSet, place: ObjectSet) -> ObjectSet:
    """Instances of ``pick`` not yet inside ``place`` (inside = within the filled place footprint)."""
    region = ndimage.binary_fill_holes(place.mask >= THRESHOLD)
    remaining = [
        inst for inst in pick.instances if (inst.mask & region).sum() < INSIDE_FRACTION * inst.pixels
    ]
    return pick.keep(remaining) if remaining else pick


def _goal(ctx: Context, pick: ObjectSet, place: ObjectSet, relation: str) -> GoalValue:
    override = ctx.grounding.goal_masks(ctx.obs)
    if override is not None:
        return GoalValue(ObjectSet(override[0]), ObjectSet(override[1]), relation)
    if relation in IN_RELATIONS:
        pick = outstanding(pick, place)
    return GoalValue(pick, place, relation)


def _do(ctx: Context, *args: Any) -> Plan:
    *goals, action = args
    return Plan(tuple(PlanStep(goal, action) for goal in goals))


def _concat(ctx: Context, first: Plan, second: Plan) -> Plan:
    return Plan(first.steps + second.steps)


MASK_OPS = OpTable(
    {
        "scene": _scene,
        "filter": _filter,
        "relate": _relate,
        "obj_union": _union,
        "goal": _goal,
        "do": _do,
        "action_concat": _concat,
    }
)
"""The executor's implementation of every DSL operation over soft masks."""


class _NodeNamingInterpreter(Interpreter):
    """An interpreter whose failures name the program node that failed."""

    def _eval(self, node: Call, context: Any, path: str, trace: Trace) -> Any:
        try:
            return super()._eval(node, context, path, trace)
        except EmptyGroundingError as err:
            raise ExecutionError(f"{format_program(node)} (at {path}): {err}") from None


class ProgramExecutor:
    """Runs programs with one grounding backend and hands plan steps to one action backend."""

    def __init__(self, grounding: GroundingBackend, action: ActionBackend, ops: OpTable = MASK_OPS) -> None:
        self.grounding = grounding
        self.action = action
        self.interpreter = _NodeNamingInterpreter(ops)

    def execute(self, program: Call, obs: Observation) -> Execution:
        """Evaluate ``program`` on ``obs``; the value is a ``Plan`` and the trace holds every mask."""
        return self.interpreter.run(program, Context(obs, self.grounding))

    def act(self, plan: Plan, obs: Observation, step: int = 0) -> ActionResult:
        """Call the action backend for plan step ``step`` (the last step repeats past the end)."""
        if not plan.steps:
            raise ExecutionError("the plan has no steps")
        chosen = plan.steps[min(step, len(plan.steps) - 1)]
        request = ActionRequest(
            obs, chosen.goal.pick.mask, chosen.goal.place.mask, chosen.action, chosen.goal.relation
        )
        return self.action.act(request)
