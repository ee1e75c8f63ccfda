"""towers-of-hanoi: the solver, the episode's goals and parts, move progress, and the scripted oracle."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from progport.core.vocabulary import colors_for
from progport.tasks.env import TabletopEnv
from progport.tasks.library._careful_pick_place import CarefulPickPlace
from progport.tasks.library.towers_of_hanoi import (
    GOAL_PEG,
    HANOI_LOCATIONS,
    SITE_CONCEPTS,
    STAND,
    START_PEG,
    TowersOfHanoi,
    solve_hanoi,
)
from progport.tasks.seeds import split_seed
from progport.testing.sim import reset_state

MakeEnv = Callable[..., TabletopEnv]


@pytest.fixture(scope="module")
def env(make_env: MakeEnv) -> TabletopEnv:
    return make_env("towers-of-hanoi", "test")


@given(st.integers(1, 7), st.permutations([0, 1, 2]))
def test_solver_gives_the_shortest_legal_sequence(n: int, pegs: list[int]) -> None:
    source, target, spare = pegs
    moves = solve_hanoi(n, source, target, spare)
    assert len(moves) == 2**n - 1
    stacks: list[list[int]] = [[], [], []]
    stacks[source] = list(range(n - 1, -1, -1))  # bottom (largest) first
    for ring, a, b in moves:
        assert stacks[a] and stacks[a][-1] == ring, "only a top ring may move"
        assert not stacks[b] or stacks[b][-1] > ring, "never a larger ring on a smaller one"
        stacks[b].append(stacks[a].pop())
    assert stacks[target] == list(range(n - 1, -1, -1))


def test_episode_has_seven_moves_named_by_colour_and_peg(env: TabletopEnv) -> None:
    obs, info = reset_state(env, split_seed("test", 3))
    scene = env.scene
    assert scene is not None
    goals = scene.goals
    assert len(goals) == 7 and sum(g.share for g in goals) == pytest.approx(1.0)
    rings = {o.id: o for o in obs.objects.values() if o.category == "ring"}
    assert len(rings) == 3 and len({r.color for r in rings.values()}) == 3
    assert {r.color for r in rings.values()} <= set(colors_for("test"))
    expected = [(ring, peg) for ring, _, peg in solve_hanoi(3, START_PEG, GOAL_PEG, 1)]
    sizes = sorted(rings, key=lambda r: rings[r].size[0])  # ring ids, smallest first
    for goal, (ring, peg) in zip(goals, expected, strict=True):
        assert goal.objects == (sizes[ring],)
        text = TowersOfHanoi.template.format(
            color=rings[sizes[ring]].color, hanoi_loc=HANOI_LOCATIONS[peg]
        )
        assert goal.instruction == text
    assert obs.instruction == goals[0].instruction
    assert info["max_steps"] == 14


def test_peg_sites_are_painted_with_the_instruction_concepts(env: TabletopEnv) -> None:
    obs, _ = reset_state(env, split_seed("test", 4))
    sites = sorted((o for o in obs.objects.values() if o.virtual), key=lambda o: o.id)
    assert [s.name for s in sites] == list(HANOI_LOCATIONS)
    assert [s.concepts for s in sites] == list(SITE_CONCEPTS)
    for site in sites:
        assert (obs.segm == site.id).sum() >= 5, f"{site.name} is not visible in the segmentation"
    lighter, middle, darker = (np.array(s.pose[:2]) for s in sites)
    assert np.linalg.norm(middle - lighter) == pytest.approx(STAND.peg_spacing)
    assert np.linalg.norm(darker - lighter) == pytest.approx(2 * STAND.peg_spacing)
    # The current move's place mask is the named peg site; its pick mask is the top ring.
    assert obs.place_target is not None and obs.pick_target is not None
    place_ids = set(np.unique(obs.segm[obs.place_target]).tolist())
    assert place_ids == {sites[GOAL_PEG].id}
    top = min((o for o in obs.objects.values() if o.category == "ring"), key=lambda o: o.size[0])
    assert set(np.unique(obs.segm[obs.pick_target]).tolist()) == {top.id}


def test_a_move_counts_only_with_the_ring_down_on_its_peg(env: TabletopEnv) -> None:
    env.reset(seed=split_seed("test", 5))
    scene = env.scene
    assert scene is not None
    goal = scene.goals[0]
    ring = goal.objects[0]
    (tx, ty, tz), orn = goal.targets[0]
    scene.set_pose(ring, ((tx + 0.004, ty, tz), orn))
    assert env.task.progress(scene, 0) == 1.0
    scene.set_pose(ring, ((tx, ty, tz + STAND.peg_height + 0.01), orn))  # above the peg's top
    assert env.task.progress(scene, 0) == 0.0
    scene.set_pose(ring, ((tx + 0.03, ty, tz), orn))  # beside the peg
    assert env.task.progress(scene, 0) == 0.0


@pytest.mark.parametrize("attempt", [0, 1])
def test_oracle_solves_in_seven_moves(env: TabletopEnv, attempt: int) -> None:
    assert isinstance(env.primitive, CarefulPickPlace)
    env.reset(seed=split_seed("test", attempt))
    total, steps, terminated = 0.0, 0, False
    while not terminated and steps < 14:
        action = env.demonstrator_action()
        assert action is not None
        _, reward, terminated, _, info = env.step(action)
        total += reward
        steps += 1
        assert info["primitive"]["ok"], info["primitive"]
    assert terminated and total == pytest.approx(1.0)
    assert steps == 7
