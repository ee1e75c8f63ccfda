"""Executes programs on observations: grounding masks per module, goals, and the plan they make.

Semantics: ``scene()`` is the grounding's map of every object (the simulator's segmentation for
privileged groundings, the paper's uniform map otherwise); ``filter(x, c)`` is the elementwise min of
x and the grounding of c, except for spatial words, which select among the instances of x;
``obj_union`` is the elementwise max; ``obj_span`` both sets and the region between them (the convex
hull of their supports, for align's "from A to B"); ``relate`` keeps instances of x on side rel of y;
``goal`` pairs the object to move with its target (dropping instances already ``in`` the target); ``do`` binds
goals to an action constant; ``action_concat`` runs plans in sequence. Acting on a plan step is the
pipeline's business (``progport.pipeline.rollout``): execution knows nothing of action modules.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from progport.core.records import Observation, Privileged
from progport.dsl import spatial
from progport.dsl.grounding import AnyGrounding, PrivilegedGrounding
from progport.dsl.interpreter import Execution, Interpreter, OpTable, Trace
from progport.dsl.objects import ObjectSet, convex_hull, outstanding
from progport.dsl.printer import format_program
from progport.dsl.program import Call
from progport.errors import ProgportError

IN_RELATIONS = frozenset({"in", "into"})


class ExecutionError(ProgportError):
    """A program could not be executed; the message names the node (program text and path)."""


class EmptyGroundingError(ProgportError):
    """A module produced an empty mask (the executor adds which node it was); ``word``: the concept or
    relation that matched nothing (None for a span)."""

    def __init__(self, message: str, word: str | None = None) -> None:
        super().__init__(message)
        self.word = word


class NothingMatches(ExecutionError):
    """Nothing in the scene matches a word: which ``word``, the failing ``step`` (its program text) and
    its ``path``, and the ``trace`` of every module computed before it (for pictures)."""

    def __init__(self, message: str, word: str | None, step: str, path: str, trace: Trace) -> None:
        super().__init__(message)
        self.word = word
        self.step = step
        self.path = path
        self.trace = trace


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

    def step(self, index: int) -> PlanStep:
        """Plan step ``index`` (the last step repeats past the end)."""
        if not self.steps:
            raise ExecutionError("the plan has no steps")
        return self.steps[min(index, len(self.steps) - 1)]


@dataclass(frozen=True)
class Context:
    """What every op implementation sees: the observation, the grounding, and privileged data if any.

    ``privileged`` is handed on only to a ``PrivilegedGrounding``: ops reach perception through
    ``ground`` and ``scene``, never through the record itself (the gt op table aside, which is a
    privileged variant by construction).
    """

    obs: Observation
    grounding: AnyGrounding
    privileged: Privileged | None = None

    def _simulator(self) -> Privileged:
        if self.privileged is None:
            raise ExecutionError(
                f"grounding {self.grounding.name!r} reads the simulator's segmentation and object metadata, "
                "which this observation does not carry (e.g. an image given by file)"
            )
        return self.privileged

    def ground(self, concept: str) -> np.ndarray:
        """The grounding of ``concept`` as float32 in [0, 1]."""
        if isinstance(self.grounding, PrivilegedGrounding):
            raw = self.grounding.ground(self.obs, self._simulator(), concept)
        else:
            raw = self.grounding.ground(self.obs, concept)
        return np.clip(raw, 0.0, 1.0).astype(np.float32)

    def scene(self) -> np.ndarray:
        """The grounding's map of every object."""
        if isinstance(self.grounding, PrivilegedGrounding):
            raw = self.grounding.scene(self.obs, self._simulator())
        else:
            raw = self.grounding.scene(self.obs)
        return np.clip(raw, 0.0, 1.0).astype(np.float32)


def _scene(ctx: Context) -> ObjectSet:
    return ObjectSet(ctx.scene())


def _filter(ctx: Context, objects: ObjectSet, concept: str) -> ObjectSet:
    if spatial.is_spatial(concept):
        result = spatial.select(objects, concept)
    else:
        result = ObjectSet(np.minimum(objects.mask, ctx.ground(concept)))
    if result.empty:
        raise EmptyGroundingError(f"nothing in the scene matches {concept!r}", concept)
    return result


def _relate(ctx: Context, objects: ObjectSet, reference: ObjectSet, relation: str) -> ObjectSet:
    result = spatial.relate(objects, reference, relation)
    if result.empty:
        raise EmptyGroundingError(f"no object is {relation!r} of the reference", relation)
    return result


def _union(ctx: Context, a: ObjectSet, b: ObjectSet) -> ObjectSet:
    return ObjectSet(np.maximum(a.mask, b.mask))


def _span(ctx: Context, a: ObjectSet, b: ObjectSet) -> ObjectSet:
    """Both sets and everything between them: their maps, and the convex hull of their supports at the
    weaker set's peak (a rope laid from a to b lies inside it)."""
    if a.empty or b.empty:
        raise EmptyGroundingError("a span needs both of its ends")
    hull = convex_hull(a.support | b.support)
    level = min(float(a.mask.max()), float(b.mask.max()))
    return ObjectSet(np.maximum(np.maximum(a.mask, b.mask), hull.astype(np.float32) * level))


def _goal(ctx: Context, pick: ObjectSet, place: ObjectSet, relation: str) -> GoalValue:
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
        "obj_span": _span,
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
            step = format_program(node)
            raise NothingMatches(f"{step} (at {path}): {err}", err.word, step, path, trace) from None


class ProgramExecutor:
    """Runs programs with one grounding (and the op table it asks for, the standard one otherwise)."""

    def __init__(self, grounding: AnyGrounding, ops: OpTable | None = None) -> None:
        self.grounding = grounding
        self.interpreter = _NodeNamingInterpreter(ops or grounding.ops or MASK_OPS)

    def execute(self, program: Call, obs: Observation, privileged: Privileged | None = None) -> Execution:
        """Evaluate ``program`` on ``obs``; the value is a ``Plan`` and the trace holds every mask.

        ``privileged`` reaches only a privileged grounding; vision-only groundings never see it.
        """
        handed = privileged if self.grounding.privileged else None
        return self.interpreter.run(program, Context(obs, self.grounding, handed))

    def plan(self, program: Call, obs: Observation, privileged: Privileged | None = None) -> Plan:
        """The plan ``program`` denotes on ``obs`` (``execute`` without the trace)."""
        value = self.execute(program, obs, privileged).value
        if not isinstance(value, Plan):
            raise ExecutionError(f"{format_program(program)} does not denote a plan")
        return value
