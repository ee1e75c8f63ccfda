"""Per-step diagnosis of a Transporter action model against the scripted oracle, on the same states.

Every episode is played by ``progport.pipeline.rollout.episode.run_episode`` (the loop of
``progport run``) with the policy ``build_policy`` makes for ``--grounding gt --action transporter``,
so the episode proceeds exactly as in evaluation and its score equals ``progport run``'s for that
seed. Two thin wrappers watch it: before each step the policy wrapper also asks the env's scripted
expert (``TabletopEnv.demonstrator_action``, the demos' expert) what it would do on the same state; the env
wrapper records the reward and where the moved object really went. The benchmark reads privileged
state (scene poses, goals, masks) for that; the model sees only what it sees in ``progport run``.

Per step (one JSON line each): the primitive; pick-and-place: model vs expert pick xy, place xy,
yaw (pose1.yaw - pose0.yaw, wrapped, modulo the object's symmetry), the place the expert would use
had it picked where the model did (``place_cond``), where the object would land by the model's rigid
motion vs the expert's landing (the target), whether the pick pixel lies in the gt pick mask, the
landing in the gt place mask, the nearest goal target to the landing (wrong hole / peg), the object's
pose after the step; push: start, end, direction and length vs the expert's, the angle between the
push and the line from its start to the zone centre, whether the blade lands on a block, how many
blocks outside the zone lie in its swath, where it stops relative to the zone centre; the step
reward and the primitive's outcome. A summary table per task is printed (median / p90 of the
errors, fractions on target / within 1 and 2 cm / within 15 degrees, mean reward) with the episode
scores.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/action_diagnosis.py assembling-kits --episodes 10 \
        --threads 1 --out /tmp/diag
    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/action_diagnosis.py towers-of-hanoi separating-small-piles \
        --episodes 3 --split test --threads 1 --out /tmp/diag
    .venv/bin/python benchmarks/action_diagnosis.py --summarize /tmp/diag/*.steps.jsonl

Writes ``OUT/TASK.steps.jsonl`` (one line per step) and ``OUT/TASK.episodes.json`` (scores, seconds).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

if TYPE_CHECKING:
    from progport.core.records import Action, Observation, Privileged
    from progport.pipeline.rollout.policy import Decision, Policy
    from progport.tasks.base import Goal
    from progport.tasks.env import EnvStep, TabletopEnv

ROT_OK_DEG = 15.0


# ----- small geometry helpers --------------------------------------------------------------------
def _wrap(angle: float) -> float:
    return float((angle + math.pi) % (2 * math.pi) - math.pi)


def _signed_mod(angle: float, symmetry: float) -> float:
    """``angle`` reduced into [-symmetry/2, symmetry/2) (symmetry 2*pi: plain wrap)."""
    return float((angle + symmetry / 2) % symmetry - symmetry / 2)


def _rot(vec: tuple[float, float], angle: float) -> tuple[float, float]:
    c, s = math.cos(angle), math.sin(angle)
    return (c * vec[0] - s * vec[1], s * vec[0] + c * vec[1])


def _dist(a: Sequence[float], b: Sequence[float]) -> float:
    return float(math.hypot(a[0] - b[0], a[1] - b[1]))


def _pixel(x: float, y: float) -> tuple[int, int] | None:
    from progport.core import workspace as ws

    rows, cols = ws.xy_to_pix(x, y)
    u, v = int(rows), int(cols)
    if 0 <= u < ws.HEIGHT and 0 <= v < ws.WIDTH:
        return u, v
    return None


def _at(mask: np.ndarray | None, x: float, y: float) -> bool | None:
    if mask is None:
        return None
    pix = _pixel(x, y)
    return bool(mask[pix]) if pix is not None else False


def _id_at(ids: np.ndarray, x: float, y: float) -> int:
    pix = _pixel(x, y)
    return int(ids[pix]) if pix is not None else 0


def _deg(rad: float | None) -> float | None:
    return None if rad is None else round(math.degrees(rad), 3)


def _r(value: float | None, nd: int = 5) -> float | None:
    return None if value is None else round(float(value), nd)


def _landing(action: Action, centre: tuple[float, float]) -> tuple[float, float]:
    """Where the object centre at ``centre`` ends up when sucked at pose0 and set down at pose1."""
    delta = _wrap(action.pose1.yaw - action.pose0.yaw)
    off = _rot((centre[0] - action.pose0.x, centre[1] - action.pose0.y), delta)
    return (action.pose1.x + off[0], action.pose1.y + off[1])


# ----- per-step measurements ---------------------------------------------------------------------
def pick_place_record(
    env: TabletopEnv,
    goal: Goal | None,
    priv: Privileged,
    model: Action,
    expert: Action | None,
    bins: int,
    grid: tuple[float, float],
) -> dict[str, Any]:
    """Model vs expert on one pick-and-place state (before the step)."""
    from progport.tasks.geometry import quat_yaw

    scene = env.scene
    assert scene is not None
    segm = priv.segm
    rec: dict[str, Any] = {}
    m_delta = _wrap(model.pose1.yaw - model.pose0.yaw)
    m_obj = _id_at(segm, model.pose0.x, model.pose0.y)
    rec["model_pick"] = [_r(model.pose0.x), _r(model.pose0.y)]
    rec["model_place"] = [_r(model.pose1.x), _r(model.pose1.y)]
    rec["model_yaw_deg"] = _deg(m_delta)
    rec["model_obj"] = m_obj
    rec["pick_on_target"] = _at(priv.pick_target, model.pose0.x, model.pose0.y)
    goal_objects = tuple(goal.objects) if goal is not None else ()
    rec["pick_on_goal_object"] = m_obj in goal_objects
    rec["pick_on_any_object"] = m_obj != 0 and m_obj in scene.objects() and not _is_fixed(scene, m_obj)
    if expert is None:
        rec["expert"] = None
        return rec
    e_delta = _wrap(expert.pose1.yaw - expert.pose0.yaw)
    e_obj = _id_at(segm, expert.pose0.x, expert.pose0.y)
    rec["expert"] = {
        "pick": [_r(expert.pose0.x), _r(expert.pose0.y)],
        "place": [_r(expert.pose1.x), _r(expert.pose1.y)],
        "yaw_deg": _deg(e_delta),
        "obj": e_obj,
    }
    rec["same_object"] = m_obj == e_obj
    rec["pick_err"] = _r(_dist(model.pose0.as_tuple(), expert.pose0.as_tuple()))
    rec["place_err"] = _r(_dist(model.pose1.as_tuple(), expert.pose1.as_tuple()))
    symmetry = 2 * math.pi
    if goal is not None and e_obj in goal_objects:
        symmetry = goal.symmetry(goal_objects.index(e_obj))
    rec["symmetry_deg"] = _deg(symmetry)
    if symmetry > 0:
        signed = _signed_mod(_wrap(m_delta - e_delta), symmetry)
        rec["yaw_err_signed_deg"] = _deg(signed)
        rec["yaw_err_deg"] = _deg(abs(signed))
    else:  # yaw ignored by the goal (rings)
        rec["yaw_err_signed_deg"] = rec["yaw_err_deg"] = None
    rec["yaw_err_raw_deg"] = _deg(abs(_wrap(m_delta - e_delta)))  # without symmetry
    if symmetry > 0:  # the smallest error any rotation bin could reach (quantisation floor)
        best = min(abs(_signed_mod(_wrap(2 * math.pi * b / bins - e_delta), symmetry)) for b in range(bins))
        rec["yaw_floor_deg"] = _deg(best)
        rec["yaw_bins_off"] = round((abs(signed) - best) / (2 * math.pi / bins), 2)
    (ex, ey, _), e_orn = scene.pose(e_obj) if e_obj else ((math.nan, math.nan, 0.0), (0, 0, 0, 1))
    e_land = _landing(expert, (ex, ey))
    rec["expert_landing"] = [_r(e_land[0]), _r(e_land[1])]
    if m_obj and m_obj in scene.objects():
        (mx, my, _), _ = scene.pose(m_obj)
        m_land = _landing(model, (mx, my))
        rec["model_landing"] = [_r(m_land[0]), _r(m_land[1])]
        rec["landing_in_place_mask"] = _at(priv.place_target, *m_land)
        if goal is not None and goal.metric == "zone" and goal.zone is not None:
            pts = scene.world_points(m_obj)
            moved = _move_points(pts, model, m_delta)
            rec["pred_inside_fraction"] = _r(float(goal.zone.contains(moved).mean()), 4)
            rec["pred_overhang"] = _r(_overhang(goal.zone, moved))
        if m_obj == e_obj:
            rec["landing_err"] = _r(_dist(m_land, e_land))
            # the place the expert would choose had it sucked the object where the model did
            off = _rot((ex - model.pose0.x, ey - model.pose0.y), e_delta)
            cond = (e_land[0] - off[0], e_land[1] - off[1])
            rec["place_cond"] = [_r(cond[0]), _r(cond[1])]
            rec["place_cond_err"] = _r(_dist(model.pose1.as_tuple(), cond))
            rec["place_grid_floor"] = _r(_grid_floor(cond, grid))  # best any model pixel could do
            rec["pick_to_centre"] = _r(_dist(model.pose0.as_tuple(), (ex, ey)))
            rec["expert_pick_to_centre"] = _r(_dist(expert.pose0.as_tuple(), (ex, ey)))
            rec["obj_yaw_before_deg"] = _deg(quat_yaw(e_orn))
        rec.update(_nearest_target(env, goal, m_land))
    return rec


def _overhang(zone: Any, points: np.ndarray) -> float:
    """How far (m) the farthest of ``points`` lies outside the zone's footprint (0 if all inside)."""
    from progport.tasks.geometry import apply, invert

    local = apply(invert(zone.pose), points)
    out = np.maximum(np.abs(local[:, :2]) - 0.5 * np.array(zone.size[:2]), 0.0)
    return float(np.max(np.hypot(out[:, 0], out[:, 1]))) if len(out) else 0.0


def _tilt(quat: Sequence[float]) -> float:
    """Angle (radians) between a body's z axis and the world's z axis."""
    qx, qy, _qz, _qw = (float(c) for c in quat)
    return float(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))))


def _is_fixed(scene: Any, obj: int) -> bool:
    try:
        return obj not in scene.movable()
    except Exception:  # virtual parts (holes, sites) are not bodies
        return True


def _move_points(points: np.ndarray, action: Action, delta: float) -> np.ndarray:
    c, s = math.cos(delta), math.sin(delta)
    rel = points[:, :2] - np.array([action.pose0.x, action.pose0.y])
    out = points.copy()
    out[:, 0] = action.pose1.x + c * rel[:, 0] - s * rel[:, 1]
    out[:, 1] = action.pose1.y + s * rel[:, 0] + c * rel[:, 1]
    return out


def _nearest_target(env: TabletopEnv, goal: Goal | None, land: tuple[float, float]) -> dict[str, Any]:
    """The goal target (over every pose goal of the scene) nearest to ``land``: right hole/peg or another."""
    scene = env.scene
    assert scene is not None
    if goal is None or goal.metric != "pose":
        return {}
    here = [t[0][:2] for t in goal.targets]
    others: list[tuple[float, float]] = []
    for g in scene.goals:
        if g.metric != "pose":
            continue
        for t in g.targets:
            xy = (float(t[0][0]), float(t[0][1]))
            if min(_dist(xy, h) for h in here) > 0.01 and all(_dist(xy, o) > 0.01 for o in others):
                others.append(xy)
    d_here = min(_dist(land, h) for h in here)
    d_other = min((_dist(land, o) for o in others), default=math.inf)
    return {
        "landing_to_target": _r(d_here),
        "landing_to_other_target": _r(d_other) if math.isfinite(d_other) else None,
        "wrong_target": bool(d_other < d_here and d_other <= goal.pos_eps + 0.005),
        "pos_eps": goal.pos_eps,
    }


def push_record(
    env: TabletopEnv, goal: Goal | None, priv: Privileged, model: Action, expert: Action | None
) -> dict[str, Any]:
    """Model vs expert on one push state (before the step)."""
    from progport.tasks.piles import BLADE_HALF, BLADE_WIDTH
    from progport.tasks.reward import zone_fractions

    scene = env.scene
    assert scene is not None
    rec: dict[str, Any] = {}
    s0, s1 = (model.pose0.x, model.pose0.y), (model.pose1.x, model.pose1.y)
    length = _dist(s0, s1)
    direction = math.atan2(s1[1] - s0[1], s1[0] - s0[0])
    rec["model_start"] = [_r(s0[0]), _r(s0[1])]
    rec["model_end"] = [_r(s1[0]), _r(s1[1])]
    rec["model_len"] = _r(length)
    rec["model_dir_deg"] = _deg(direction)
    rec["start_on_target_mask"] = _at(priv.pick_target, *s0)
    if goal is None or goal.zone is None:
        rec["expert"] = None
        return rec
    zone = goal.zone
    zc = (float(zone.pose[0][0]), float(zone.pose[0][1]))
    fractions = zone_fractions(scene, goal)
    pos = np.array([scene.pose(o)[0][:2] for o in goal.objects])
    side = float(scene.record(goal.objects[0]).info.size[0])
    todo = fractions < 1.0
    rec["blocks_not_in_zone"] = int(todo.sum())
    rec["blocks_fully_out"] = int((fractions <= 0.0).sum())
    to_zone = math.atan2(zc[1] - s0[1], zc[0] - s0[0])
    rec["aim_err_deg"] = _deg(abs(_wrap(direction - to_zone)))
    rec["start_to_zone"] = _r(_dist(s0, zc))
    rec["end_in_zone"] = bool(zone.contains(np.array([[s1[0], s1[1], 0.0]]))[0])
    unit = np.array([math.cos(direction), math.sin(direction)])
    rec["end_short_of_centre"] = _r(float((np.array(zc) - np.array(s1)) @ unit))  # >0: stops before centre
    rec.update(_swath(pos, todo, s0, unit, length, side, BLADE_WIDTH, BLADE_HALF, "model"))
    if todo.any():
        d = np.hypot(pos[todo, 0] - s0[0], pos[todo, 1] - s0[1])
        rec["start_to_nearest_block"] = _r(float(d.min()))
    if expert is None:
        rec["expert"] = None
        return rec
    e0, e1 = (expert.pose0.x, expert.pose0.y), (expert.pose1.x, expert.pose1.y)
    e_len = _dist(e0, e1)
    e_dir = math.atan2(e1[1] - e0[1], e1[0] - e0[0])
    e_unit = np.array([math.cos(e_dir), math.sin(e_dir)])
    rec["expert"] = {
        "start": [_r(e0[0]), _r(e0[1])],
        "end": [_r(e1[0]), _r(e1[1])],
        "len": _r(e_len),
        "dir_deg": _deg(e_dir),
        "end_short_of_centre": _r(float((np.array(zc) - np.array(e1)) @ e_unit)),
    }
    rec["expert_end_short"] = rec["expert"]["end_short_of_centre"]
    rec["start_err"] = _r(_dist(s0, e0))
    rec["end_err"] = _r(_dist(s1, e1))
    rec["dir_err_deg"] = _deg(abs(_wrap(direction - e_dir)))
    rec["len_ratio"] = _r(length / e_len if e_len > 0 else None, 3)
    rec.update(_swath(pos, todo, e0, e_unit, e_len, side, BLADE_WIDTH, BLADE_HALF, "expert"))
    return rec


def _swath(
    pos: np.ndarray,
    todo: np.ndarray,
    start: tuple[float, float],
    unit: np.ndarray,
    length: float,
    side: float,
    blade_width: float,
    blade_half: float,
    who: str,
) -> dict[str, Any]:
    """Blocks (outside the zone) the blade would sweep, and whether it lands on one (as ``free_start``)."""
    rel = pos - np.array(start)
    along = rel @ unit
    lateral = np.abs(rel @ np.array([-unit[1], unit[0]]))
    in_swath = (lateral <= blade_width / 2 + side / 2) & (along >= -side / 2) & (along <= length)
    lands_on = (np.abs(along) < blade_half + side / 2) & (lateral < blade_width / 2)
    return {
        f"{who}_swept": int((in_swath & todo).sum()),
        f"{who}_swept_in_zone": int((in_swath & ~todo).sum()),  # blocks already inside, pushed along
        f"{who}_start_on_block": bool(lands_on.any()),
    }


# ----- the wrappers around run_episode's policy and env ------------------------------------------
class Watch:
    """Shared state of one episode's wrappers: the pending step's record and all finished ones."""

    def __init__(self, env: TabletopEnv, task: str, seed: int, bins: int, grid: tuple[float, float]) -> None:
        self.env = env
        self.bins = bins  # the model's rotation bins
        self.grid = grid  # the model's pixel pitch in metres (along x, along y)
        self.task = task
        self.seed = seed
        self.pending: dict[str, Any] | None = None
        self.steps: list[dict[str, Any]] = []


class WatchedPolicy:
    """The evaluation policy, plus the expert's action and the model-vs-expert record of each state."""

    def __init__(self, policy: Policy, watch: Watch) -> None:
        self.policy = policy
        self.watch = watch

    def decide(self, obs: Observation, privileged: Privileged | None = None, repeat: int = 0) -> Decision:
        watch, env = self.watch, self.watch.env
        try:
            decision = self.policy.decide(obs, privileged, repeat)
        except Exception as err:
            watch.steps.append({"task": watch.task, "seed": watch.seed, "step": env.steps, "error": str(err)})
            raise
        assert privileged is not None and env.tracker is not None
        expert = env.demonstrator_action()
        goal = env.tracker.goal
        model = decision.result.action
        rec: dict[str, Any] = {
            "task": watch.task,
            "seed": watch.seed,
            "step": env.steps,
            "goal_index": env.tracker.current,
            "repeat": repeat,
            "instruction": obs.instruction,
            "primitive": model.primitive,
            "expert_primitive": expert.primitive if expert is not None else None,
            "pick_prob": _r(float(decision.result.pick_scores.max()), 4),
            "place_prob": _r(float(decision.result.place_scores.max()), 4),
        }
        if model.primitive == "push":
            rec.update(push_record(env, goal, privileged, model, expert))
        else:
            rec.update(pick_place_record(env, goal, privileged, model, expert, watch.bins, watch.grid))
        watch.pending = rec
        return decision


class WatchedEnv:
    """The evaluation env; each ``act`` completes the pending record with reward and outcome."""

    def __init__(self, env: TabletopEnv, watch: Watch) -> None:
        self.env = env
        self.watch = watch
        self.task = env.task
        self.config = env.config

    @property
    def max_steps(self) -> int:
        return self.env.max_steps

    def begin(self, seed: int | None = None) -> EnvStep:
        return self.env.begin(seed)

    def act(self, action: Any) -> EnvStep:
        from progport.tasks.geometry import quat_yaw

        out = self.env.act(action)
        rec = self.watch.pending or {"task": self.watch.task, "seed": self.watch.seed}
        self.watch.pending = None
        rec["reward"] = _r(float(out.reward), 6)
        tracker = self.env.tracker
        rec["total_after"] = _r(float(tracker.total if tracker is not None else math.nan), 6)
        rec["primitive_ok"] = out.primitive.ok if out.primitive is not None else None
        rec["primitive_reason"] = (out.primitive.reason if out.primitive is not None else None) or out.invalid_action
        rec["done"] = bool(out.terminated or out.truncated)
        scene = self.env.scene
        if rec.get("primitive") == "push" and scene is not None and rec.get("goal_index") is not None:
            from progport.tasks.reward import zone_fractions

            goal = scene.goals[rec["goal_index"]]  # the goal the push was for (the tracker may be past it)
            if goal.zone is not None:
                rec["blocks_not_in_zone_after"] = int((zone_fractions(scene, goal) < 1.0).sum())
        obj = rec.get("model_obj")
        if scene is not None and obj and rec.get("expert_landing") and obj in scene.objects():
            (x, y, z), orn = scene.pose(obj)
            rec["obj_after"] = [_r(x), _r(y), _r(z)]
            rec["tilt_after_deg"] = _deg(_tilt(orn))
            if rec.get("model_landing"):
                rec["exec_err"] = _r(_dist((x, y), rec["model_landing"]))  # physics vs rigid motion
            if rec.get("same_object"):
                rec["after_to_expert_landing"] = _r(_dist((x, y), rec["expert_landing"]))
                if rec.get("obj_yaw_before_deg") is not None and rec.get("symmetry_deg"):
                    sym = math.radians(rec["symmetry_deg"])
                    want = math.radians(rec["obj_yaw_before_deg"] + rec["expert"]["yaw_deg"])
                    rec["after_yaw_err_deg"] = _deg(abs(_signed_mod(_wrap(quat_yaw(orn) - want), sym)))
        self.watch.steps.append(rec)
        return out


def _rotation_bins(policy: Policy) -> int:
    """The action model's number of rotation bins (24 if it does not say)."""
    config = getattr(getattr(policy, "action", None), "config", None)
    return int(getattr(config, "n_rotations", 24))


def _grid(policy: Policy) -> tuple[float, float]:
    """The action model's pixel pitch in metres (x, y); the heightmap's if it does not say."""
    from progport.core import workspace as ws

    config = getattr(getattr(policy, "action", None), "config", None)
    rows, cols = getattr(config, "scale", (1, 1))
    return (ws.PIXEL_SIZE * cols, ws.PIXEL_SIZE * rows)


def _grid_floor(xy: tuple[float, float], grid: tuple[float, float]) -> float:
    """Distance from ``xy`` to the nearest model-pixel centre (pixel centres at MIN + (k + 1/2) * pitch)."""
    from progport.core import workspace as ws

    out = []
    for value, low, pitch in ((xy[0], ws.X_MIN, grid[0]), (xy[1], ws.Y_MIN, grid[1])):
        k = math.floor((value - low) / pitch)
        out.append(abs(value - (low + (k + 0.5) * pitch)))
    return float(math.hypot(*out))


# ----- running -----------------------------------------------------------------------------------
def run_task(
    task: str, split: str, seeds: Sequence[int], out: Path, checkpoint: Path | None
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Play ``seeds`` of ``task`` as ``progport run --grounding gt --action transporter`` does; records."""
    from progport.commands import _options as opt
    from progport.pipeline.rollout.build import build_env, build_policy
    from progport.pipeline.rollout.episode import run_episode

    config = opt.run_config(
        grounding="gt",
        action="transporter",
        device="cpu",
        checkpoint=checkpoint,
        clip_checkpoint=None,
        grounding_checkpoint=None,
        lexicon=None,
        env={"task": task, "split": split, "renderer": "fast"},
        episodes={"count": len(seeds), "first_seed": seeds[0] if seeds else None},
    )
    policy = build_policy(config)
    env = build_env(config)
    steps: list[dict[str, Any]] = []
    episodes: list[dict[str, Any]] = []
    path = out / f"{task}.steps.jsonl"
    try:
        with path.open("w") as fh:
            for seed in seeds:
                watch = Watch(env, task, seed, _rotation_bins(policy), _grid(policy))
                started = time.perf_counter()
                cpu = time.process_time()
                result = run_episode(
                    cast("TabletopEnv", WatchedEnv(env, watch)),
                    cast("Policy", WatchedPolicy(policy, watch)),
                    seed,
                )
                ep = {
                    "task": task,
                    "split": split,
                    "seed": seed,
                    "score": round(100 * result.reward, 3),
                    "steps": result.steps,
                    "errors": list(result.errors),
                    "seconds": round(time.perf_counter() - started, 2),
                    "cpu_seconds": round(time.process_time() - cpu, 2),
                }
                episodes.append(ep)
                for rec in watch.steps:
                    fh.write(json.dumps(rec) + "\n")
                fh.flush()
                steps.extend(watch.steps)
                print(
                    f"{task} seed {seed}: score {ep['score']:.1f} in {ep['steps']} steps "
                    f"({ep['seconds']:.1f} s)",
                    file=sys.stderr,
                    flush=True,
                )
    finally:
        env.close()
    (out / f"{task}.episodes.json").write_text(json.dumps(episodes, indent=1) + "\n")
    return steps, episodes


# ----- summary -----------------------------------------------------------------------------------
def _values(steps: Sequence[dict[str, Any]], key: str) -> np.ndarray:
    vals = [s.get(key) for s in steps]
    return np.array([float(v) for v in vals if v is not None and not isinstance(v, bool)], dtype=np.float64)


def _stat(steps: Sequence[dict[str, Any]], key: str, scale: float = 1.0) -> str:
    """``median / p90`` of a numeric field (times ``scale``)."""
    vals = _values(steps, key) * scale
    if not vals.size:
        return "-"
    return f"{np.median(vals):.2f} / {np.percentile(vals, 90):.2f}"


def _frac(steps: Sequence[dict[str, Any]], key: str) -> str:
    """Share of steps where a boolean field is true."""
    vals = [bool(s[key]) for s in steps if s.get(key) is not None]
    return f"{np.mean(vals):.2f}" if vals else "-"


def _within(steps: Sequence[dict[str, Any]], key: str, limit: float) -> str:
    vals = _values(steps, key)
    return f"{np.mean(vals <= limit):.2f}" if vals.size else "-"


def _at_least(steps: Sequence[dict[str, Any]], key: str, limit: float) -> str:
    vals = _values(steps, key)
    return f"{np.mean(vals >= limit):.2f}" if vals.size else "-"


def _mean(steps: Sequence[dict[str, Any]], key: str) -> str:
    vals = _values(steps, key)
    return f"{vals.mean():.4f}" if vals.size else "-"


def _more_outside(steps: Sequence[dict[str, Any]]) -> str:
    pairs = [
        (s["blocks_not_in_zone"], s["blocks_not_in_zone_after"])
        for s in steps
        if s.get("blocks_not_in_zone") is not None and s.get("blocks_not_in_zone_after") is not None
    ]
    return f"{np.mean([b > a for a, b in pairs]):.2f}" if pairs else "-"


Row = tuple[str, Callable[[Sequence[dict[str, Any]]], str]]

PICK_PLACE_ROWS: list[Row] = [
    ("steps", lambda s: str(len(s))),
    ("mean reward", lambda s: _mean(s, "reward")),
    ("share of steps with reward 0", lambda s: _within(s, "reward", 1e-9)),
    ("pick on gt pick mask", lambda s: _frac(s, "pick_on_target")),
    ("pick on the expert's object", lambda s: _frac(s, "same_object")),
    ("pick err vs expert, cm (med/p90)", lambda s: _stat(s, "pick_err", 100)),
    ("place err vs expert, cm", lambda s: _stat(s, "place_err", 100)),
    ("place err vs expert|model pick, cm", lambda s: _stat(s, "place_cond_err", 100)),
    (
        "  within 1 cm / 2 cm",
        lambda s: f"{_within(s, 'place_cond_err', 0.01)} / {_within(s, 'place_cond_err', 0.02)}",
    ),
    ("  model-grid floor of that, cm", lambda s: _stat(s, "place_grid_floor", 100)),
    ("landing err (rigid motion), cm", lambda s: _stat(s, "landing_err", 100)),
    (
        "  within 1 cm / 2 cm",
        lambda s: f"{_within(s, 'landing_err', 0.01)} / {_within(s, 'landing_err', 0.02)}",
    ),
    ("object after step vs target, cm", lambda s: _stat(s, "after_to_expert_landing", 100)),
    ("physics: after vs rigid landing, cm", lambda s: _stat(s, "exec_err", 100)),
    ("object tilted > 5 deg after step", lambda s: _at_least(s, "tilt_after_deg", 5.0)),
    ("yaw err mod symmetry, deg", lambda s: _stat(s, "yaw_err_deg")),
    ("  within 15 deg", lambda s: _within(s, "yaw_err_deg", ROT_OK_DEG)),
    ("  quantisation floor, deg", lambda s: _stat(s, "yaw_floor_deg")),
    ("  bins off beyond the floor", lambda s: _stat(s, "yaw_bins_off")),
    ("  share >= 1 bin off", lambda s: _at_least(s, "yaw_bins_off", 0.99)),
    ("object yaw err after step, deg", lambda s: _stat(s, "after_yaw_err_deg")),
    ("landing in gt place mask", lambda s: _frac(s, "landing_in_place_mask")),
    ("landing on another hole/peg", lambda s: _frac(s, "wrong_target")),
    ("predicted fully inside zone", lambda s: _at_least(s, "pred_inside_fraction", 0.999)),
    ("predicted overhang past the zone, cm", lambda s: _stat(s, "pred_overhang", 100)),
    ("primitive ok", lambda s: _frac(s, "primitive_ok")),
]

PUSH_ROWS: list[Row] = [
    ("steps", lambda s: str(len(s))),
    ("mean reward", lambda s: _mean(s, "reward")),
    ("share of steps with reward <= 0", lambda s: _within(s, "reward", 1e-9)),
    ("start err vs expert, cm (med/p90)", lambda s: _stat(s, "start_err", 100)),
    ("  start within 2 cm", lambda s: _within(s, "start_err", 0.02)),
    ("end err vs expert, cm", lambda s: _stat(s, "end_err", 100)),
    ("direction err vs expert, deg", lambda s: _stat(s, "dir_err_deg")),
    ("  within 15 deg", lambda s: _within(s, "dir_err_deg", ROT_OK_DEG)),
    ("aim err: push vs start->zone centre, deg", lambda s: _stat(s, "aim_err_deg")),
    ("length model / expert", lambda s: _stat(s, "len_ratio")),
    ("model length, cm", lambda s: _stat(s, "model_len", 100)),
    ("end short of zone centre (model), cm", lambda s: _stat(s, "end_short_of_centre", 100)),
    ("end short of zone centre (expert), cm", lambda s: _stat(s, "expert_end_short", 100)),
    ("push ends inside zone", lambda s: _frac(s, "end_in_zone")),
    ("start to nearest out-of-zone block, cm", lambda s: _stat(s, "start_to_nearest_block", 100)),
    ("blocks swept, model", lambda s: _stat(s, "model_swept")),
    ("blocks swept, expert", lambda s: _stat(s, "expert_swept")),
    ("model sweeps >= 1 block", lambda s: _at_least(s, "model_swept", 1)),
    ("in-zone blocks in swath, model", lambda s: _stat(s, "model_swept_in_zone")),
    ("in-zone blocks in swath, expert", lambda s: _stat(s, "expert_swept_in_zone")),
    ("model blade lands on a block", lambda s: _frac(s, "model_start_on_block")),
    ("expert blade lands on a block", lambda s: _frac(s, "expert_start_on_block")),
    ("blocks not in zone before step", lambda s: _stat(s, "blocks_not_in_zone")),
    ("steps that leave more blocks outside", lambda s: _more_outside(s)),
    ("primitive ok", lambda s: _frac(s, "primitive_ok")),
]


def _table(rows: list[Row], groups: list[tuple[str, Sequence[dict[str, Any]]]]) -> list[str]:
    width = max(len(name) for name, _ in rows) + 2
    cols = [name for name, _ in groups]
    out = ["    " + " " * width + "".join(f"{c:>16s}" for c in cols)]
    for name, fn in rows:
        out.append("    " + f"{name:{width}s}" + "".join(f"{fn(g) if g else '-':>16s}" for _, g in groups))
    return out


def summarize(task: str, steps: Sequence[dict[str, Any]], episodes: Sequence[dict[str, Any]] | None) -> str:
    """A plain-text table of one task's step statistics (all steps, first tries, retries) and scores."""
    acted = [s for s in steps if "reward" in s]
    lines = [f"== {task}: {len(acted)} steps" + (f", {len(episodes)} episodes" if episodes else "")]
    if episodes:
        scores = [e["score"] for e in episodes]
        secs = [e["seconds"] for e in episodes]
        lines.append(
            f"  episode scores: mean {np.mean(scores):.1f}  [{', '.join(f'{s:.1f}' for s in scores)}]"
            f"  ({np.mean(secs):.1f} s/episode)"
        )
    for primitive, rows in (("pick_place", PICK_PLACE_ROWS), ("push", PUSH_ROWS)):
        mine = [s for s in acted if s.get("primitive") == primitive and s.get("expert")]
        if not mine:
            continue
        groups: list[tuple[str, Sequence[dict[str, Any]]]] = [("all", mine)]
        if primitive == "pick_place":  # first try at each instruction vs retries of an unchanged one
            groups += [
                ("first try", [s for s in mine if s.get("repeat") == 0]),
                ("retries", [s for s in mine if s.get("repeat", 0) > 0]),
            ]
        else:
            groups += [
                ("steps 0-4", [s for s in mine if s.get("step", 0) < 5]),
                ("steps 5+", [s for s in mine if s.get("step", 0) >= 5]),
            ]
        lines.append(f"  {primitive}:")
        lines += _table(rows, groups)
        if primitive == "pick_place":
            yaws = _values(mine, "yaw_err_signed_deg")
            if yaws.size:
                bins = np.round(yaws / 15.0).astype(int)
                vals, counts = np.unique(bins, return_counts=True)
                hist = " ".join(f"{v:+d}:{c}" for v, c in zip(vals, counts, strict=True))
                lines.append(f"    signed yaw err in 15-deg bins (bin:count): {hist}")
    no_expert = [s for s in acted if not s.get("expert")]
    if no_expert:
        lines.append(
            f"  steps where the expert had no action (goal done or nothing visible): {len(no_expert)}"
        )
    errors = [s for s in steps if "error" in s]
    if errors:
        lines.append(f"  failed decisions: {len(errors)} (first: {errors[0]['error'][:100]})")
    reasons: dict[str, int] = {}
    for s in acted:
        if s.get("primitive_reason"):
            reasons[s["primitive_reason"]] = reasons.get(s["primitive_reason"], 0) + 1
    if reasons:
        lines.append("  primitive failures: " + "; ".join(f"{k}: {v}" for k, v in reasons.items()))
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0] if __doc__ else None)
    p.add_argument("tasks", nargs="*", help="task ids (see `progport tasks`)")
    p.add_argument("--split", default="test")
    p.add_argument("--episodes", type=int, default=3, help="episodes per task")
    p.add_argument("--seed", type=int, default=None, help="first seed (default: the split's first; +2 each)")
    p.add_argument("--threads", type=int, default=1, help="torch / BLAS threads")
    p.add_argument("--checkpoint", type=Path, default=None, help="transporter checkpoint (default: shipped)")
    p.add_argument("--out", type=Path, default=Path("/tmp/diag"), help="output folder")
    p.add_argument(
        "--summarize", nargs="+", type=Path, default=None, help="only tabulate these steps JSONL files"
    )
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    if args.summarize:
        for path in args.summarize:
            steps = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
            ep_path = path.with_name(path.name.replace(".steps.jsonl", ".episodes.json"))
            episodes = json.loads(ep_path.read_text()) if ep_path.exists() else None
            print(summarize(steps[0]["task"] if steps else path.stem, steps, episodes))
        return 0
    if not args.tasks:
        print("give at least one task (or --summarize FILES)", file=sys.stderr)
        return 2
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, str(args.threads))
    import torch

    torch.set_num_threads(args.threads)
    from progport.tasks.seeds import split_seed

    args.out.mkdir(parents=True, exist_ok=True)
    for task in args.tasks:
        seeds = [
            split_seed(args.split, i) if args.seed is None else args.seed + 2 * i
            for i in range(args.episodes)
        ]
        steps, episodes = run_task(task, args.split, seeds, args.out, args.checkpoint)
        print(summarize(task, steps, episodes), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
