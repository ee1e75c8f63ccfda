"""Executor semantics over masks: filters, spatial descriptors, relate, goal, union, concat, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from progport.backends.action import create_action
from progport.backends.grounding import create_grounding
from progport.backends.grounding.base import GroundingBackend
from progport.dsl import parse_program
from progport.dsl.executor import (
    MASK_OPS,
    Context,
    EmptyGroundingError,
    ExecutionError,
    Plan,
    ProgramExecutor,
    outstanding,
)
from progport.dsl.objects import ObjectSet
from progport.tasks import workspace as ws
from progport.tasks.records import ObjectInfo, Observation

H, W = ws.HEIGHT, ws.WIDTH


def scene_obs() -> Observation:
    """Two brown boxes (left id 1 at small y, right id 2), a star (3) between them, a red block (4)
    inside the left box, a blue block (5) outside."""
    segm = np.zeros((H, W), np.int32)
    segm[20:100, 40:120] = 1
    segm[220:300, 40:120] = 2
    segm[150:170, 70:90] = 3
    segm[50:60, 70:80] = 4  # inside box 1's footprint
    segm[180:190, 20:30] = 5
    info = {
        1: ObjectInfo(1, "brown box", "box", frozenset({"box", "brown"})),
        2: ObjectInfo(2, "brown box", "box", frozenset({"box", "brown"})),
        3: ObjectInfo(3, "star", "shape", frozenset({"star"})),
        4: ObjectInfo(4, "red block", "block", frozenset({"block", "red"})),
        5: ObjectInfo(5, "blue block", "block", frozenset({"block", "blue"})),
    }
    return Observation(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), segm, "", info)


def run(text: str) -> Plan:
    executor = ProgramExecutor(create_grounding("oracle"), create_action("heuristic"))
    value = executor.execute(parse_program(text), scene_obs()).value
    assert isinstance(value, Plan)
    return value


def ids_of(mask: np.ndarray) -> set[int]:
    return set(np.unique(scene_obs().segm[mask >= 0.5]).tolist()) - {0}


def test_left_and_right_select_instances_by_y() -> None:
    plan = run("do(goal(filter(scene(), star), filter(filter(filter(scene(), box), brown), left), in), pack)")
    assert ids_of(plan.steps[0].goal.place.mask) == {1}
    plan = run(
        "do(goal(filter(scene(), star), filter(filter(filter(scene(), box), brown), right), in), pack)"
    )
    assert ids_of(plan.steps[0].goal.place.mask) == {2}


def test_relate_keeps_instances_on_the_named_side_of_the_reference() -> None:
    text = "do(goal(filter(scene(), star), relate(filter(scene(), box), filter(scene(), star), {rel}), in), pack)"
    assert ids_of(run(text.format(rel="left")).steps[0].goal.place.mask) == {1}
    assert ids_of(run(text.format(rel="right")).steps[0].goal.place.mask) == {2}


def test_goal_in_drops_objects_already_inside() -> None:
    plan = run(
        "do(goal(filter(scene(), block), filter(filter(filter(scene(), box), brown), left), in), pack)"
    )
    assert ids_of(plan.steps[0].goal.pick.mask) == {5}


def test_union_and_concat() -> None:
    text = (
        "action_concat(do(goal(obj_union(filter(filter(scene(), block), red), filter(filter(scene(), block), blue)), "
        "filter(scene(), box), in), pack), do(goal(filter(scene(), star), filter(scene(), box), in), pack))"
    )
    plan = run(text)
    assert len(plan.steps) == 2
    assert ids_of(plan.steps[1].goal.pick.mask) == {3}


def test_empty_grounding_names_the_node() -> None:
    with pytest.raises(ExecutionError, match=r"filter\(scene\(\), hexagon\).*hexagon"):
        run("do(goal(filter(scene(), hexagon), filter(scene(), box), in), pack)")


def test_act_returns_pick_inside_pick_mask() -> None:
    executor = ProgramExecutor(create_grounding("oracle"), create_action("heuristic"))
    obs = scene_obs()
    plan = executor.execute(
        parse_program("do(goal(filter(scene(), star), filter(scene(), box), in), pack)"), obs
    ).value
    action = executor.act(plan, obs).action
    u, v = ws.xy_to_pix(action.pose0.x, action.pose0.y)
    assert obs.segm[u, v] == 3


def test_outstanding_keeps_all_when_everything_is_inside() -> None:
    place = np.zeros((H, W), np.float32)
    place[0:100, 0:100] = 1
    pick = np.zeros((H, W), np.float32)
    pick[10:20, 10:20] = 1
    assert outstanding(ObjectSet(pick), ObjectSet(place)).mask.sum() == 100


class FixedGrounding(GroundingBackend):
    """Grounds every concept to a given mask (exercises the executor's composition only)."""

    def __init__(self, masks: dict[str, np.ndarray]) -> None:
        self.masks = masks

    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        return self.masks[concept]


masks = hnp.arrays(np.float32, (H, W), elements=st.sampled_from([0.0, 0.25, 0.5, 1.0]))


@settings(max_examples=25, deadline=None)
@given(masks, masks, masks)
def test_filter_and_union_follow_min_max_laws(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
    """Composed filters are min, unions max: commutative, associative, idempotent, bounded."""
    obs = Observation(
        np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), np.zeros((H, W), np.int32), ""
    )
    ctx = Context(obs, FixedGrounding({"a": a, "b": b, "c": c}))
    union = MASK_OPS.get("obj_union")
    full = ObjectSet(np.ones((H, W), np.float32))

    def filt(x: ObjectSet, word: str) -> np.ndarray:
        try:
            return MASK_OPS.get("filter")(ctx, x, word).mask
        except EmptyGroundingError:
            return np.minimum(x.mask, ctx.grounding.ground(obs, word))

    ab = filt(ObjectSet(filt(full, "a")), "b")
    ba = filt(ObjectSet(filt(full, "b")), "a")
    assert np.array_equal(ab, ba) and np.array_equal(ab, np.minimum(a, b))
    assert np.array_equal(filt(ObjectSet(filt(full, "a")), "a"), a)
    left = union(ctx, ObjectSet(a), union(ctx, ObjectSet(b), ObjectSet(c))).mask
    right = union(ctx, union(ctx, ObjectSet(a), ObjectSet(b)), ObjectSet(c)).mask
    assert np.array_equal(left, right)
    assert (ab <= a).all() and (a <= union(ctx, ObjectSet(a), ObjectSet(b)).mask).all()
