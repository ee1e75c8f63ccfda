"""Executor semantics over masks: filters, spatial descriptors, relate, goal, union, concat, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from progport.backends.action import ActionRequest, create_action
from progport.backends.grounding import create_grounding
from progport.core import workspace as ws
from progport.core.records import ObjectInfo, Observation, Privileged
from progport.dsl import parse_program
from progport.dsl.executor import (
    MASK_OPS,
    Context,
    EmptyGroundingError,
    ExecutionError,
    Plan,
    ProgramExecutor,
)
from progport.dsl.grounding import Grounding
from progport.dsl.objects import ObjectSet, outstanding
from progport.testing.sim import SimState

H, W = ws.HEIGHT, ws.WIDTH


def scene_obs() -> SimState:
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
    obs = Observation(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), "")
    return SimState(obs, Privileged(segm, info))


def run(text: str) -> Plan:
    state = scene_obs()
    return ProgramExecutor(create_grounding("oracle")).plan(parse_program(text), state.obs, state.privileged)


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


def test_span_covers_both_ends_and_the_region_between_them() -> None:
    """The span of two boxes is their convex hull: the star between them is inside, the block beside is not."""
    boxes = "filter(filter(scene(), box), left), filter(filter(scene(), box), right)"
    plan = run(f"do(goal(filter(scene(), star), obj_span({boxes}), to), align)")
    span = plan.step(0).goal.place.mask
    assert span[20:300, 40:120].min() == 1.0 and span[160, 80] == 1.0  # the boxes, the star between
    assert span[185, 25] == 0.0 and span.sum() == 280 * 80  # the blue block beside, nothing else


@settings(max_examples=25, deadline=None)
@given(
    st.integers(0, H - 1),
    st.integers(0, W - 1),
    st.integers(0, H - 1),
    st.integers(0, W - 1),
    st.sampled_from([0.25, 1.0]),
)
def test_span_of_two_points_is_the_segment_between_them(
    r0: int, c0: int, r1: int, c1: int, level: float
) -> None:
    """Every pixel centre on the segment between two one-pixel sets is in their span, at the weaker peak."""
    assume((r0, c0) != (r1, c1))
    a, b = np.zeros((H, W), np.float32), np.zeros((H, W), np.float32)
    a[r0, c0], b[r1, c1] = 1.0, level
    obs = Observation(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), "")
    span = MASK_OPS.get("obj_span")(Context(obs, FixedGrounding({})), ObjectSet(a), ObjectSet(b)).mask
    assert span[r0, c0] == 1.0 and span[r1, c1] == level
    steps = max(abs(r1 - r0), abs(c1 - c0))
    for t in range(1, steps):
        r, c = r0 + (r1 - r0) * t / steps, c0 + (c1 - c0) * t / steps
        if r == int(r) and c == int(c):
            assert span[int(r), int(c)] == level
    assert span.max() == 1.0 and (span > 0).sum() <= 2 * (steps + 1)


def test_empty_grounding_names_the_node() -> None:
    with pytest.raises(ExecutionError, match=r"filter\(scene\(\), hexagon\).*hexagon"):
        run("do(goal(filter(scene(), hexagon), filter(scene(), box), in), pack)")


def test_act_returns_pick_inside_pick_mask() -> None:
    state = scene_obs()
    plan = run("do(goal(filter(scene(), star), filter(scene(), box), in), pack)")
    action = create_action("heuristic").act(ActionRequest.for_step(state.obs, plan.step(0))).action
    u, v = ws.xy_to_pix(action.pose0.x, action.pose0.y)
    assert state.segm[u, v] == 3


def test_outstanding_keeps_all_when_everything_is_inside() -> None:
    place = np.zeros((H, W), np.float32)
    place[0:100, 0:100] = 1
    pick = np.zeros((H, W), np.float32)
    pick[10:20, 10:20] = 1
    assert outstanding(ObjectSet(pick), ObjectSet(place)).mask.sum() == 100


def test_outstanding_counts_blocks_across_a_narrow_box_as_inside() -> None:
    place = np.zeros((H, W), np.float32)  # a narrow box's floor and left wall; its right wall is lost
    place[100:200, 58:80] = 1
    pick = np.zeros((H, W), np.float32)
    pick[120:140, 60:82] = pick[160:180, 60:82] = 1  # two blocks across the box, over its right wall
    pick[20:40, 20:40] = 1  # one still on the table
    place[pick > 0] = 0  # the blocks hide the floor: holes open to the outside, none to fill
    left = outstanding(ObjectSet(pick), ObjectSet(place)).mask
    assert left[20:40, 20:40].all() and left.sum() == 400


class FixedGrounding(Grounding):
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
    obs = Observation(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), "")
    ctx = Context(obs, FixedGrounding({"a": a, "b": b, "c": c}))
    union = MASK_OPS.get("obj_union")
    full = ObjectSet(np.ones((H, W), np.float32))

    def filt(x: ObjectSet, word: str) -> np.ndarray:
        try:
            return MASK_OPS.get("filter")(ctx, x, word).mask
        except EmptyGroundingError:
            return np.minimum(x.mask, ctx.ground(word))

    ab = filt(ObjectSet(filt(full, "a")), "b")
    ba = filt(ObjectSet(filt(full, "b")), "a")
    assert np.array_equal(ab, ba) and np.array_equal(ab, np.minimum(a, b))
    assert np.array_equal(filt(ObjectSet(filt(full, "a")), "a"), a)
    left = union(ctx, ObjectSet(a), union(ctx, ObjectSet(b), ObjectSet(c))).mask
    right = union(ctx, union(ctx, ObjectSet(a), ObjectSet(b)), ObjectSet(c)).mask
    assert np.array_equal(left, right)
    assert (ab <= a).all() and (a <= union(ctx, ObjectSet(a), ObjectSet(b)).mask).all()


def blob(mask: np.ndarray, rows: slice, cols: slice, value: float) -> np.ndarray:
    mask[rows, cols] = value
    return mask


def test_support_is_relative_to_the_peak_of_a_soft_map() -> None:
    """A weak map (peak 0.3) keeps its strong region: support = pixels >= half the peak."""
    weak = np.zeros((H, W), np.float32)
    blob(weak, slice(20, 40), slice(20, 40), 0.3)  # the object
    blob(weak, slice(200, 220), slice(100, 120), 0.1)  # background noise below half the peak
    objects = ObjectSet(weak)
    assert not objects.empty
    assert len(objects.instances) == 1 and objects.instances[0].pixels == 400
    assert ObjectSet(np.full((H, W), 1e-4, np.float32)).empty
    binary = blob(np.zeros((H, W), np.float32), slice(0, 10), slice(0, 10), 1.0)
    assert np.array_equal(ObjectSet(binary).support, binary >= 0.5)  # binary masks: the usual 0.5 cut


def test_spatial_selection_and_action_on_weak_soft_maps() -> None:
    """Two weak boxes (0.2 and 0.25): "left" picks the small-y one, and the heuristic still acts."""
    box = np.zeros((H, W), np.float32)
    blob(box, slice(20, 100), slice(40, 120), 0.2)
    blob(box, slice(220, 300), slice(40, 120), 0.25)
    star = blob(np.zeros((H, W), np.float32), slice(150, 170), slice(70, 90), 0.15)
    grounding = FixedGrounding({"box": box, "star": star})
    obs = Observation(np.zeros((H, W, 3), np.uint8), np.zeros((H, W), np.float32), "")
    program = parse_program("do(goal(filter(scene(), star), filter(filter(scene(), box), left), in), pack)")
    step = ProgramExecutor(grounding).plan(program, obs).step(0)
    place = step.goal.place.mask
    assert place[50, 80] == pytest.approx(0.2) and place[250, 80] == 0.0
    action = create_action("heuristic").act(ActionRequest.for_step(obs, step)).action
    assert 150 <= ws.xy_to_pix(action.pose0.x, action.pose0.y)[0] < 170
    assert 20 <= ws.xy_to_pix(action.pose1.x, action.pose1.y)[0] < 100


def test_convex_hull_tests_only_the_bounding_box_and_fills_the_same_pixels() -> None:
    """``convex_hull`` tests the pixels of its points' bounding box only (the serving latency, issue 30
    item 5): the very pixels the half-plane test over the whole image fills."""
    from scipy.spatial import ConvexHull

    from progport.dsl.objects import convex_hull

    rng = np.random.default_rng(7)
    rows, cols = np.indices((64, 48))
    for _ in range(200):
        region = np.zeros((64, 48), bool)
        for _ in range(int(rng.integers(1, 4))):
            r, c, h, w = rng.integers(0, 64), rng.integers(0, 48), rng.integers(2, 20), rng.integers(2, 20)
            region |= (rows - r) ** 2 / h**2 + (cols - c) ** 2 / w**2 <= 1
        region &= rng.random(region.shape) < 0.6
        points = np.argwhere(region).astype(np.float64)
        if len(points) < 3 or np.linalg.matrix_rank(points - points[0]) < 2:
            continue
        equations = ConvexHull(points).equations
        grid = np.stack([rows.ravel(), cols.ravel()], axis=1).astype(np.float64)
        whole = np.all(grid @ equations[:, :2].T + equations[:, 2] <= 1e-9, axis=1).reshape(region.shape)
        assert np.array_equal(convex_hull(region), whole | region)
