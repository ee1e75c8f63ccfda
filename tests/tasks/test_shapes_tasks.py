"""The seven kitting-shape tasks: scene contents, instruction truthfulness in world geometry, oracles."""

from __future__ import annotations

import math
import re
import string
from collections.abc import Iterator

import numpy as np
import pytest

from progport.core import vocabulary
from progport.core.records import ObjectInfo, Observation
from progport.tasks.env import TabletopEnv
from progport.tasks.instructions import LOCATIONS, RELATIONS
from progport.tasks.registry import get_task
from progport.tasks.seeds import split_seed
from progport.testing.sim import reset_state

SHAPE_TASKS = {
    "packing-shapes": ("train", "val", "test", "heldout"),
    "assembling-kits": ("train", "val", "test", "heldout"),
    "packing-prepositions": ("train", "val", "test", "heldout"),
    "packing-color-box": ("test", "val"),
    "packing-location-box": ("test", "val"),
    "packing-nested-prepositions": ("test", "val"),
    "pushing-shapes": ("test", "val"),
}
SEEDS = (10001, 10003, 10005)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> str:
    return str(tmp_path_factory.mktemp("cache"))


@pytest.fixture(scope="module")
def envs(cache_dir: str) -> Iterator[dict[tuple[str, str], TabletopEnv]]:
    made: dict[tuple[str, str], TabletopEnv] = {}
    yield made
    for env in made.values():
        env.close()


def _env(
    envs: dict[tuple[str, str], TabletopEnv], cache_dir: str, task: str, split: str = "test"
) -> TabletopEnv:
    if (task, split) not in envs:
        envs[(task, split)] = TabletopEnv(task, split, cache_dir=cache_dir)
    return envs[(task, split)]


_ALTERNATIVES = {
    "shape": vocabulary.SHAPES,
    "ref": vocabulary.SHAPES,
    "ref2": vocabulary.SHAPES,
    "color": tuple(vocabulary.COLORS),
    "square_color": tuple(vocabulary.COLORS),
    "rel": RELATIONS,
    "rel2": RELATIONS,
    "loc": (*LOCATIONS, *(f"{w} " for w in LOCATIONS), ""),
}


def _slots(task: str, instruction: str) -> dict[str, str]:
    """Read the template's slot values back out of an instruction (each slot from its vocabulary)."""
    template = get_task(task).template
    pattern, seen = "", set()
    for literal, field, _, _ in string.Formatter().parse(template):
        pattern += re.escape(literal)
        if field is not None:
            words = "|".join(re.escape(w) for w in sorted(_ALTERNATIVES[field], key=len, reverse=True))
            pattern += f"(?P={field})" if field in seen else f"(?P<{field}>{words})"
            seen.add(field)
    match = re.fullmatch(pattern, instruction)
    assert match, f"{instruction!r} does not follow {template!r}"
    return match.groupdict()


def _y(info: ObjectInfo) -> float:
    return info.pose[1]


def _by(obs: Observation, category: str) -> list[ObjectInfo]:
    return [o for o in obs.objects.values() if o.category == category]


def _shape(obs: Observation, name: str, color: str | None = None) -> ObjectInfo:
    hits = [o for o in _by(obs, "shape") if o.shape == name and (color is None or o.color == color)]
    assert len(hits) == 1, f"{color} {name}: {len(hits)} matches"
    return hits[0]


def _target_box(env: TabletopEnv) -> int:
    assert env.scene is not None
    return env.scene.goals[0].place_parts[0]


def _relate(items: list[ObjectInfo], refs: list[ObjectInfo], relation: str) -> list[ObjectInfo]:
    """World-frame "left of" / "right of" on centres (left = smaller y), as the executor computes it."""
    sign = -1.0 if relation.startswith("left") else 1.0
    return [o for o in items if any(sign * (_y(o) - _y(r)) > 0 for r in refs)]


def _run_oracle(env: TabletopEnv, seed: int) -> float:
    env.reset(seed=seed)
    total = 0.0
    while (action := env.demonstrator_action()) is not None:
        _, reward, terminated, truncated, info = env.step(action)
        assert "invalid_action" not in info
        total += reward
        if terminated or truncated:
            break
    return total


def test_tasks_are_registered_with_their_splits() -> None:
    for task, splits in SHAPE_TASKS.items():
        cls = get_task(task)
        assert cls.splits == splits
        assert (cls.__doc__ or "").count("Success:") == 1


@pytest.mark.parametrize("task", sorted(SHAPE_TASKS))
def test_split_vocabulary(task: str, envs: dict, cache_dir: str) -> None:
    for split in SHAPE_TASKS[task]:
        env = _env(envs, cache_dir, task, split)
        obs, _ = reset_state(env, split_seed(split, 0))
        shapes_seen = {o.shape for o in obs.objects.values() if o.category == "shape"}
        colours = {o.color for o in obs.objects.values() if o.category == "shape"}
        assert shapes_seen <= set(vocabulary.shapes_for(split))
        assert colours <= set(vocabulary.colors_for(split))
        words = set(obs.instruction.split())
        if vocabulary.vocabulary_of(split) == "train":  # train and heldout; val draws the test words
            assert not words & vocabulary.test_only_words(), obs.instruction


def test_packing_shapes_scene(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "packing-shapes")
    for seed in SEEDS:
        obs, _ = reset_state(env, seed)
        shapes = [o.shape for o in _by(obs, "shape")]
        assert len(shapes) == 5 and len(set(shapes)) == 5
        slots = _slots("packing-shapes", obs.instruction)
        target = _shape(obs, slots["shape"])
        assert obs.pick_target is not None and obs.place_target is not None
        assert target.goal == 0 and obs.pick_target[obs.segm == target.id].all()
        assert obs.place_target[obs.segm == _target_box(env)].all()
        assert [b.concepts for b in _by(obs, "box")] == [frozenset({"box", "brown"})]


def test_packing_reward_is_binary(envs: dict, cache_dir: str) -> None:
    """A shape only half in the box scores 0; wholly inside scores 1 (no partial credit)."""
    env = _env(envs, cache_dir, "packing-shapes")
    env.reset(seed=10001)
    scene = env.scene
    assert scene is not None
    task = env.task
    obj = scene.goals[0].objects[0]
    region = scene.extras["region"]
    (bx, by, _), orn = region.pose
    assert task.progress(scene, 0) == 0.0
    scene.client.resetBasePositionAndOrientation(obj, (bx, by, 0.02), orn)
    assert task.progress(scene, 0) == 1.0
    scene.client.resetBasePositionAndOrientation(obj, (bx, by + 0.5 * region.size[1], 0.02), orn)
    assert task.progress(scene, 0) == 0.0


def test_color_box_names_the_target_colour(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "packing-color-box")
    for seed in SEEDS:
        obs, _ = reset_state(env, seed)
        slots = _slots("packing-color-box", obs.instruction)
        boxes = _by(obs, "box")
        assert len(boxes) == 2 and boxes[0].color != boxes[1].color
        named = [b for b in boxes if b.color == slots["color"]]
        assert [b.id for b in named] == [_target_box(env)]


def test_location_box_side_is_unambiguous(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "packing-location-box")
    for seed in SEEDS:
        obs, _ = reset_state(env, seed)
        loc = _slots("packing-location-box", obs.instruction)["loc"]
        boxes = sorted(_by(obs, "box"), key=_y)
        assert all(b.color == "brown" for b in boxes)
        assert _y(boxes[1]) - _y(boxes[0]) > 0.3
        assert (boxes[0] if loc == "left" else boxes[1]).id == _target_box(env)


def test_prepositions_pick_exactly_the_target_box(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "packing-prepositions")
    for seed in SEEDS:
        obs, _ = reset_state(env, seed)
        slots = _slots("packing-prepositions", obs.instruction)
        ref = _shape(obs, slots["ref"])
        assert ref.shape != slots["shape"]
        chosen = _relate(_by(obs, "box"), [ref], slots["rel"])
        assert [b.id for b in chosen] == [_target_box(env)]
        assert all(abs(_y(b) - _y(ref)) >= 0.1 - 0.021 for b in _by(obs, "box"))


def test_nested_prepositions_agree_under_both_readings(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "packing-nested-prepositions")
    for seed in (*SEEDS, 10007, 10009):
        obs, _ = reset_state(env, seed)
        s = _slots("packing-nested-prepositions", obs.instruction)
        boxes, shapes = _by(obs, "box"), _by(obs, "shape")
        ref, ref2 = _shape(obs, s["ref"]), _shape(obs, s["ref2"])
        # box rel (the ref that is rel2 the ref2)
        inner = _relate([o for o in shapes if o.shape == s["ref"]], [ref2], s["rel2"])
        reading_a = _relate(boxes, inner, s["rel"])
        # (box rel the ref) rel2 the ref2
        reading_b = _relate(_relate(boxes, [ref], s["rel"]), [ref2], s["rel2"])
        assert [b.id for b in reading_a] == [b.id for b in reading_b] == [_target_box(env)]


def test_assembling_kits_holes_and_locations(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "assembling-kits")
    repeated = 0
    for seed in range(10001, 10031, 2):
        obs, _ = reset_state(env, seed)
        scene = env.scene
        assert scene is not None
        holes = [o for o in obs.objects.values() if o.category == "hole"]
        assert len(holes) == 5 and all(o.virtual and "hole" in o.concepts for o in holes)
        shapes = _by(obs, "shape")
        assert sorted(h.shape or "" for h in holes) == sorted(o.shape or "" for o in shapes)
        assert len({(o.shape, o.color) for o in shapes}) == 5
        for goal in scene.goals:
            assert goal.instruction is not None
            s = _slots("assembling-kits", goal.instruction)
            obj = scene.info(goal.objects[0])
            assert (obj.shape, obj.color) == (s["shape"], s["color"])
            hole = obs.objects[goal.place_parts[0]]
            same = sorted((h for h in holes if h.shape == s["shape"]), key=_y)
            if len(same) == 1:
                assert s["loc"] == ""
                continue
            repeated += 1
            words = ["left ", "right "] if len(same) == 2 else ["left ", "middle ", "right "]
            assert words[[h.id for h in same].index(hole.id)] == s["loc"]
            assert min(np.diff([_y(h) for h in same])) >= 0.03
            assert (
                math.hypot(hole.pose[0] - goal.targets[0][0][0], hole.pose[1] - goal.targets[0][0][1]) < 1e-9
            )
        painted = {int(i) for i in np.unique(obs.segm)}
        assert {h.id for h in holes} <= painted
    assert repeated > 0  # the seeds above include repeated shapes


def test_pushing_shapes_scene(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "pushing-shapes")
    for seed in SEEDS:
        obs, _ = reset_state(env, seed)
        s = _slots("pushing-shapes", obs.instruction)
        shapes = _by(obs, "shape")
        assert len({(o.shape, o.color) for o in shapes}) == 5
        _shape(obs, s["shape"], s["color"])
        zones = sorted(_by(obs, "zone"), key=_y)
        assert len(zones) == 2 and zones[0].color != zones[1].color
        target = zones[0] if s["loc"] == "left" else zones[1]
        assert target.color == s["square_color"] and target.id == _target_box(env)
        assert _y(zones[1]) - _y(zones[0]) > 0.2


@pytest.mark.parametrize("task", ["packing-shapes", "packing-nested-prepositions", "pushing-shapes"])
def test_oracle_solves(task: str, envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, task)
    assert _run_oracle(env, 10001) == pytest.approx(1.0)


@pytest.mark.slow
def test_oracle_assembles_a_kit_with_repeated_shapes(envs: dict, cache_dir: str) -> None:
    env = _env(envs, cache_dir, "assembling-kits")
    assert _run_oracle(env, 10003) == pytest.approx(1.0)
    assert env.scene is not None
    assert any("left " in (g.instruction or "") for g in env.scene.goals)
