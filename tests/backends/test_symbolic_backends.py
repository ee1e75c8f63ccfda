"""The gt and oracle grounding backends and the heuristic action backend on hand-made observations."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from scipy import ndimage

from progport.backends.action import ActionRequest, create_action
from progport.backends.action.heuristic import footprint
from progport.backends.action.packing import (
    FIT_YAWS,
    aligning_yaws,
    edge_angle,
    fit_place,
    landed,
    plan_place,
    snug_place,
    turned_kernel,
)
from progport.backends.grounding import create_grounding
from progport.core import workspace as ws
from progport.core.records import Action, ObjectInfo, Observation, Privileged
from progport.dsl.executor import ExecutionError, ProgramExecutor
from progport.dsl.reader import parse_program
from progport.errors import ConfigError, ProgportError
from progport.testing.sim import SimState


def make_obs() -> SimState:
    """Two blocks (red id 1, blue id 2) and a brown box (id 3) on a 320x160 grid."""
    segm = np.zeros((ws.HEIGHT, ws.WIDTH), np.int32)
    segm[40:60, 30:50] = 1
    segm[40:60, 100:120] = 2
    segm[200:280, 40:120] = 3
    objects = {
        1: ObjectInfo(1, "red block", "block", frozenset({"block", "red"}), color="red"),
        2: ObjectInfo(2, "blue block", "block", frozenset({"block", "blue"}), color="blue"),
        3: ObjectInfo(3, "brown box", "box", frozenset({"box", "brown"}), color="brown"),
    }
    rgb = np.zeros((ws.HEIGHT, ws.WIDTH, 3), np.uint8)
    height = np.zeros((ws.HEIGHT, ws.WIDTH), np.float32)
    return SimState(
        Observation(rgb, height, "pack the red block in the brown box"),
        Privileged(segm, objects, segm == 1, segm == 3),
    )


def test_oracle_grounds_concepts_from_metadata() -> None:
    obs = make_obs()
    oracle = create_grounding("oracle")
    block = oracle.ground(obs.obs, obs.privileged, "block")  # type: ignore[call-arg]
    red = oracle.ground(obs.obs, obs.privileged, "red")  # type: ignore[call-arg]
    assert block.dtype == np.float32 and block.shape == (ws.HEIGHT, ws.WIDTH)
    assert block.sum() == 800 and red.sum() == 400
    assert np.array_equal(np.minimum(block, red), (obs.segm == 1).astype(np.float32))


def test_oracle_unknown_concept_is_empty_with_warning(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING):
        state = make_obs()
        mask = create_grounding("oracle").ground(state.obs, state.privileged, "hexagon")  # type: ignore[call-arg]
    assert mask.sum() == 0
    assert "hexagon" in caplog.text


PROGRAM = "do(goal(filter(filter(scene(), block), blue), filter(filter(scene(), box), brown), in), pack)"


def test_gt_replaces_only_the_goal_masks() -> None:
    """The gt op table puts the simulator's targets into ``goal``; oracle keeps the program's masks."""
    state = make_obs()
    program = parse_program(PROGRAM)  # asks for the blue block; the episode's target is the red one
    gt_step = ProgramExecutor(create_grounding("gt")).plan(program, state.obs, state.privileged).step(0)
    oracle_step = (
        ProgramExecutor(create_grounding("oracle")).plan(program, state.obs, state.privileged).step(0)
    )
    assert np.array_equal(gt_step.goal.pick.mask > 0, state.segm == 1)
    assert np.array_equal(gt_step.goal.place.mask > 0, state.segm == 3)
    assert np.array_equal(oracle_step.goal.pick.mask > 0, state.segm == 2)
    bare = Privileged(state.segm, state.objects)
    with pytest.raises(ExecutionError, match="pick_target"):
        ProgramExecutor(create_grounding("gt")).plan(program, state.obs, bare)
    with pytest.raises(ExecutionError, match="reads the simulator"):
        ProgramExecutor(create_grounding("gt")).plan(program, state.obs, None)


@pytest.mark.parametrize("name", ["gt", "oracle", "heuristic"])
def test_backends_without_options_refuse_any(name: str) -> None:
    create = create_action if name == "heuristic" else create_grounding
    with pytest.raises(ConfigError, match=r"unknown option 'device' \(valid: none\)"):
        create(name, {"device": "cpu"})


def test_heuristic_picks_and_places_at_interior_points() -> None:
    obs = make_obs()
    pick = (obs.segm == 1).astype(np.float32)
    place = (obs.segm == 3).astype(np.float32)
    result = create_action("heuristic").act(ActionRequest(obs.obs, pick, place, "put", "in"))
    u0, v0 = ws.xy_to_pix(result.action.pose0.x, result.action.pose0.y)
    u1, v1 = ws.xy_to_pix(result.action.pose1.x, result.action.pose1.y)
    assert obs.segm[u0, v0] == 1 and 45 <= u0 <= 55 and 35 <= v0 <= 45
    assert obs.segm[u1, v1] == 3 and 230 <= u1 <= 250 and 70 <= v1 <= 90
    assert result.action.primitive == "pick_place"


def test_heuristic_push_goes_from_behind_through_target() -> None:
    obs = make_obs()
    pick = ((obs.segm == 1) | (obs.segm == 2)).astype(np.float32)
    place = (obs.segm == 3).astype(np.float32)
    action = create_action("heuristic").act(ActionRequest(obs.obs, pick, place, "push", "in")).action
    assert action.primitive == "push"
    start = np.array([action.pose0.x, action.pose0.y])
    end = np.array([action.pose1.x, action.pose1.y])
    u, v = ws.xy_to_pix(*end)
    assert obs.segm[u, v] == 3
    assert np.linalg.norm(end - start) > 0.1


def test_heuristic_empty_mask_is_a_clear_error() -> None:
    obs = make_obs()
    empty = np.zeros((ws.HEIGHT, ws.WIDTH), np.float32)
    with pytest.raises(ProgportError, match="pick mask is empty"):
        create_action("heuristic").act(
            ActionRequest(obs.obs, empty, (obs.segm == 3).astype(np.float32), "pack", "in")
        )


def test_heuristic_push_start_stays_in_the_workspace() -> None:
    obs = make_obs()
    pick = np.zeros((ws.HEIGHT, ws.WIDTH), np.float32)
    pick[0:4, 60:70] = 1  # a block at the table's -y edge
    place = (obs.segm == 3).astype(np.float32)
    action = create_action("heuristic").act(ActionRequest(obs.obs, pick, place, "push", "in")).action
    assert ws.in_workspace(action.pose0.x, action.pose0.y)


def _l_shape(mask: np.ndarray, row: int, col: int) -> None:
    mask[row : row + 10, col : col + 3] = 1.0
    mask[row + 7 : row + 10, col : col + 8] = 1.0


def test_heuristic_fits_the_footprint_into_a_hole_of_its_shape_turned() -> None:
    # an L-shaped piece and a hole of the same L turned by 90 degrees: only that turn fits, at one place
    piece = np.zeros((ws.HEIGHT, ws.WIDTH), np.float32)
    _l_shape(piece, 20, 20)
    pick = (22, 21)
    offsets = footprint(piece, pick)
    hole = np.zeros((ws.HEIGHT, ws.WIDTH), bool)
    for dr, dc in offsets:  # a +90 degree turn about z: (col, row) -> (-row, col)
        hole[200 + dc, 100 - dr] = True
    fitted = fit_place(offsets, hole)
    assert fitted is not None
    (row, col), yaw, _ = fitted
    assert (row, col) == (200, 100) and yaw == pytest.approx(np.pi / 2)
    assert fit_place(offsets, np.zeros_like(hole)) is None  # fits nowhere
    obs = make_obs().obs
    action = (
        create_action("heuristic").act(ActionRequest(obs, piece, hole.astype(np.float32), "put", "in")).action
    )
    assert action.pose1.yaw == pytest.approx(np.pi / 2)
    u0, v0 = (int(c) for c in ws.xy_to_pix(action.pose0.x, action.pose0.y))
    u1, v1 = (int(c) for c in ws.xy_to_pix(action.pose1.x, action.pose1.y))
    landed = [(u1 + dc, v1 - dr) for dr, dc in footprint(piece, (u0, v0))]  # the piece, turned about the pick
    assert all(hole[u, v] for u, v in landed) and len(landed) == hole.sum()


def test_heuristic_picks_what_is_not_in_its_target_yet() -> None:
    state = make_obs()
    blocks = np.isin(state.segm, (1, 2)).astype(np.float32)
    box = (state.segm == 3).astype(np.float32)
    placed = blocks.copy()
    placed[40:60, 100:120] = 0.0
    placed[230:250, 60:80] = 1.0  # the blue block already in the box (and larger than the red one)
    placed[225:255, 55:85] = 1.0
    action = create_action("heuristic").act(ActionRequest(state.obs, placed, box, "pack", "in")).action
    u0, v0 = ws.xy_to_pix(action.pose0.x, action.pose0.y)
    assert state.segm[u0, v0] == 1  # the red block, not the larger one inside the box
    everything_placed = np.zeros_like(blocks)
    everything_placed[225:255, 55:85] = 1.0
    again = (
        create_action("heuristic").act(ActionRequest(state.obs, everything_placed, box, "pack", "in")).action
    )
    assert 225 <= ws.xy_to_pix(again.pose0.x, again.pose0.y)[0] < 255  # nothing left outside: it still acts


def _rectangle(centre: tuple[float, float], half: tuple[float, float], angle: float) -> np.ndarray:
    """A (H, W) mask of the rectangle of half sides ``half`` (rows, cols) turned by ``angle`` about ``centre``."""
    rows, cols = np.mgrid[0 : ws.HEIGHT, 0 : ws.WIDTH].astype(np.float64)
    dr, dc = rows - centre[0], cols - centre[1]
    c, s = np.cos(angle), np.sin(angle)
    along, across = c * dr + s * dc, -s * dr + c * dc
    return (np.abs(along) <= half[0]) & (np.abs(across) <= half[1])


def test_edge_angle_reads_a_rectangles_turn_and_aligning_yaws_undo_it() -> None:
    box = _rectangle((150, 80), (20, 12), np.deg2rad(20))
    block = _rectangle((40, 40), (8, 5), np.deg2rad(-7))
    box_edges = np.rad2deg(edge_angle(np.argwhere(box)))
    assert box_edges == pytest.approx(70, abs=3)  # its edges at 20 and 110 degrees, so 70 mod 90
    offsets = footprint(block.astype(np.float32), (40, 40))
    for yaw in aligning_yaws(offsets, box):
        turned = np.rad2deg(edge_angle(np.argwhere(turned_kernel(offsets, yaw))))
        assert min(abs(turned - box_edges), 90 - abs(turned - box_edges)) < 3


def test_snug_packing_fills_a_box_with_the_blocks_cut_from_it() -> None:
    # a box (interior 41x25 px, 2 px rim) turned by 20 degrees and the two blocks cut from its interior
    # (2 px gaps at the walls and between them): the first block packed into a corner leaves room for
    # the second; placed with the most clearance (in the middle), it does not
    angle = np.deg2rad(20)
    box = _rectangle((160, 80), (22.5, 14.5), angle)
    blocks = [_rectangle((40, 40), (9, 10.5), 0.0), _rectangle((40, 120), (9, 10.5), 0.0)]
    offsets = [footprint(b.astype(np.float32), (40, c)) for b, c in zip(blocks, (40, 120), strict=True)]

    def pack(place: object) -> bool:
        free = box.copy()
        for offset in offsets:
            yaws = (0.0, *aligning_yaws(offset, free))
            fitted = place(offset, free, yaws)  # type: ignore[operator]
            if fitted is None:
                return False
            (row, col), yaw, _ = fitted
            c, s = np.cos(yaw), np.sin(yaw)
            rows = np.rint(row + s * offset[:, 1] + c * offset[:, 0]).astype(int)
            cols = np.rint(col + c * offset[:, 1] - s * offset[:, 0]).astype(int)
            assert box[rows, cols].all()  # wholly inside the box
            landed = np.zeros_like(free)
            landed[rows, cols] = True
            free &= ~ndimage.binary_closing(landed)  # a packed block hides the floor under it
        return True

    assert pack(snug_place)
    assert not pack(
        lambda offset, free, yaws: fit_place(offset, ndimage.binary_erosion(free, iterations=2), yaws)
    )


def _kd_cells(
    rng: np.random.Generator, lower: tuple[int, int], upper: tuple[int, int]
) -> list[tuple[int, int]]:
    """Sides (rows, cols) of the cells of a random KD split of a box interior, 3-pixel gaps between them."""
    size = (upper[0] - lower[0], upper[1] - lower[1])
    can = [s > 2 * 12 for s in size]
    if not any(can):
        return [size]
    axis = int(rng.choice([a for a in (0, 1) if can[a]]))
    cut = lower[axis] + 12 + int(rng.integers(0, size[axis] - 2 * 12 + 1))
    first_upper, second_lower = list(upper), list(lower)
    first_upper[axis], second_lower[axis] = cut - 1, cut + 2
    return _kd_cells(rng, lower, (first_upper[0], first_upper[1])) + _kd_cells(
        rng, (second_lower[0], second_lower[1]), upper
    )


def _pack_layout(seed: int, place: object) -> bool:
    """Pack the blocks of a random KD split (turned, scattered order) back into their turned box, thickest
    first as the heuristic picks, each step ``place(offsets, others, free, box)``; True if all went in."""
    rng = np.random.default_rng(seed)
    interior = (int(rng.integers(26, 56)), int(rng.integers(26, 56)))
    cells = _kd_cells(rng, (1, 1), (interior[0] - 1, interior[1] - 1))  # 1-pixel gaps at the walls
    angle = float(rng.uniform(0, np.pi))
    box = _rectangle((60, 60), (interior[0] / 2 + 2, interior[1] / 2 + 2), angle)[:120, :120]
    footprints = [
        footprint(
            _rectangle((60, 60), (rows / 2 - 0.5, cols / 2 - 0.5), float(rng.uniform(0, np.pi))).astype(
                np.float32
            ),
            (60, 60),
        )
        for rows, cols in cells
    ]
    free = box.copy()
    waiting = sorted(footprints, key=lambda f: -min(np.ptp(f, axis=0)))
    while waiting:
        offsets, others = waiting[0], waiting[1:]
        fitted = place(offsets, others, free, box)  # type: ignore[operator]
        if fitted is None:
            return False
        at, yaw, _ = fitted
        spot = landed(turned_kernel(offsets, yaw), at, free.shape)
        assert (spot & box).sum() == spot.sum()  # wholly inside the box
        free &= ~ndimage.binary_closing(spot)  # a packed block hides the floor under it
        waiting = others
    return True


def test_planned_packing_leaves_room_for_the_blocks_still_to_come() -> None:
    # 12 random boxes cut into 2-6 blocks (the packing-boxes-pairs layout at pixel scale): planning
    # ahead packs them all; the greedy snug packing (most contact, no look-ahead) fails some
    def yaws(offsets: np.ndarray, free: np.ndarray) -> tuple[float, ...]:
        return (*FIT_YAWS, *aligning_yaws(offsets, free))

    seeds = range(16, 28)
    planned = [
        _pack_layout(s, lambda o, rest, free, box: plan_place(o, rest, free, yaws(o, box), box))
        for s in seeds
    ]
    greedy = [_pack_layout(s, lambda o, rest, free, box: snug_place(o, free, yaws(o, box))) for s in seeds]
    assert all(planned), [s for s, ok in zip(seeds, planned, strict=True) if not ok]
    assert not all(greedy)


def _landed_pixels(action: Action, mask: np.ndarray) -> list[tuple[int, int]]:
    """Where the instance of ``mask`` under the pick point lands: turned by the place yaw about the pick point."""
    u0, v0 = (int(c) for c in ws.xy_to_pix(action.pose0.x, action.pose0.y))
    u1, v1 = (int(c) for c in ws.xy_to_pix(action.pose1.x, action.pose1.y))
    spot = landed(
        turned_kernel(footprint(mask, (u0, v0)), action.pose1.yaw - action.pose0.yaw), (u1, v1), mask.shape
    )
    return [(int(u), int(v)) for u, v in np.argwhere(spot)]


def test_heuristic_reseats_the_block_that_juts_out_once_all_are_inside() -> None:
    state = make_obs()
    box = state.segm == 3  # rows 200-279, cols 40-119
    blocks = np.zeros(box.shape, np.float32)
    blocks[210:230, 50:70] = 1.0  # wholly inside
    blocks[250:270, 105:125] = 1.0  # three quarters inside: counted inside, but it juts out of the wall
    place = (box & (blocks == 0)).astype(np.float32)
    action = create_action("heuristic").act(ActionRequest(state.obs, blocks, place, "pack", "in")).action
    u0, v0 = ws.xy_to_pix(action.pose0.x, action.pose0.y)
    assert 250 <= u0 < 270 and 105 <= v0 < 125  # the one that juts out
    assert all(box[u, v] for u, v in _landed_pixels(action, blocks))  # now wholly inside


def test_heuristic_stacks_inside_when_no_room_is_left() -> None:
    state = make_obs()
    box = state.segm == 3
    packed = np.zeros(box.shape, bool)
    packed[202:278, 42:118] = True  # the box is full: only its walls show
    block = (state.segm == 1).astype(np.float32)
    place = (box & ~packed).astype(np.float32)
    action = create_action("heuristic").act(ActionRequest(state.obs, block, place, "pack", "in")).action
    landed_at = _landed_pixels(action, block)
    assert all(box[u, v] for u, v in landed_at)  # on top of the packed blocks, within the box
    u1, v1 = ws.xy_to_pix(action.pose1.x, action.pose1.y)
    assert abs(u1 - 239.5) <= 2 and abs(v1 - 79.5) <= 2  # with the most clearance: the middle


def test_heuristic_picks_an_object_grounded_only_in_specks() -> None:
    state = make_obs()
    specks = np.zeros(state.segm.shape, np.float32)
    specks[50, 40:43] = 1.0  # three pixels of a thin object: below the executor's instance size
    action = (
        create_action("heuristic")
        .act(ActionRequest(state.obs, specks, (state.segm == 3).astype(np.float32), "pack", "in"))
        .action
    )
    u, v = ws.xy_to_pix(action.pose0.x, action.pose0.y)
    assert u == 50 and 40 <= v <= 42
