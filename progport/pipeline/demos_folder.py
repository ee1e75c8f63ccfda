"""The demonstrations folder format: a user's own recorded steps, read and checked before any is imported.

``DIR/episodes.jsonl`` holds one JSON object per step (docs/real-robot.md, "Your own demonstrations"):
``episode`` (string or integer), ``step`` (0, 1, ... within it), ``instruction``, ``rgb`` (a PNG of
the 320x160 top-down colour heightmap) and ``height`` (a .npy of its heights, metres, shape (320, 160):
rows along y, columns along x, as ``progport act`` reads), ``pick`` and ``place`` (``position`` [x, y]
or [x, y, z] metres in the workspace frame, ``rotation`` a yaw in radians or a quaternion [x, y, z, w]
about +z; default 0), and optionally ``primitive`` (``pick_place`` or ``push``) and ``task``.

``read_folder`` checks every line and every file it names (paths inside DIR, images and arrays by
``progport.io``'s readers, poses inside the workspace, numbers finite, steps numbered 0..T-1 once each)
and raises one ``DataError`` naming the file and line at the first problem, so an import writes
nothing from a folder with a bad file in it.
"""

from __future__ import annotations

import hashlib
import json
import math
import reprlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any, Final

import numpy as np

from progport.core import workspace
from progport.core.records import Action, SE2Pose
from progport.errors import ConfigError, DataError
from progport.io import jsonfile

STEPS_FILE: Final = "episodes.jsonl"
KEYS: Final = ("episode", "step", "instruction", "rgb", "height", "pick", "place", "primitive", "task")
REQUIRED: Final = ("episode", "step", "instruction", "rgb", "height", "pick", "place")
POSE_KEYS: Final = ("position", "rotation")
PRIMITIVES: Final = ("pick_place", "push")
MAX_STEPS: Final = 1000  # steps of one episode (the benchmark's longest task allows 20)
MAX_STORED_HEIGHT: Final = 6.5535  # metres: the episode format's uint16 heights at 0.1 mm
MAX_TILT: Final = 0.01  # radians a quaternion's z axis may lean from +z (a rotation about z only)


@dataclass(frozen=True)
class FolderStep:
    """One checked line of ``episodes.jsonl``: where it is, what it names, the expert's action."""

    line: int
    episode: str | int
    step: int
    instruction: str
    rgb: Path
    height: Path
    action: Action
    task: str | None


@dataclass(frozen=True)
class FolderEpisode:
    """The steps of one episode, in step order, and its task label (None: the import's ``--task``)."""

    episode: str | int
    task: str | None
    steps: tuple[FolderStep, ...]


@dataclass(frozen=True)
class DemoFolder:
    """A checked folder: its episodes in the order they first appear and the SHA-256 of every byte read."""

    root: Path
    episodes: tuple[FolderEpisode, ...]
    sha256: str

    @property
    def steps(self) -> int:
        """Number of steps over all episodes."""
        return sum(len(e.steps) for e in self.episodes)


def read_folder(root: Path) -> DemoFolder:
    """Check ``root/episodes.jsonl`` and every file it names; DataError at the first bad line or file."""
    listing = root / STEPS_FILE
    if not root.is_dir():
        raise ConfigError(f"{root}: no such folder")
    if not listing.is_file():
        raise DataError(f"{listing}: no such file (a demonstrations folder lists its steps in {STEPS_FILE})")
    try:
        raw = listing.read_bytes()
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise DataError(f"{listing}: not UTF-8 text ({err})") from None
    digest = hashlib.sha256(b"episodes.jsonl\0" + raw)
    steps: list[FolderStep] = []
    seen: dict[tuple[str, int], int] = {}
    files: dict[Path, str] = {}
    checked: set[tuple[str, Path]] = set()  # by kind too: one file named as a line's rgb and another's height
    for number, content in enumerate(text.splitlines(), start=1):
        if not content.strip():
            continue
        where = f"{listing} line {number}"
        step = _read_line(root, content, where, number)
        key = (_episode_key(step.episode), step.step)
        first = seen.get(key)
        if first is not None:
            raise DataError(
                f"{where}: episode {step.episode!r} step {step.step} appears twice (first on line {first})"
            )
        seen[key] = number
        for kind, path in (("rgb", step.rgb), ("height", step.height)):
            if (kind, path) not in checked:
                files[path] = _check_file(kind, path, where)
                checked.add((kind, path))
        steps.append(step)
    if not steps:
        raise DataError(f"{listing}: no steps (one JSON object per line)")
    for path, sha in sorted(files.items()):
        digest.update(f"{path.relative_to(root.resolve()).as_posix()}\0{sha}\n".encode())
    return DemoFolder(root, tuple(_episodes(steps, listing)), digest.hexdigest())


_SHOWN = reprlib.Repr()  # a value echoed in a message: a 400-digit step or a megabyte string cut short
_SHOWN.maxstring, _SHOWN.maxlong, _SHOWN.maxother = 80, 40, 80


def _shown(value: Any) -> str:
    """``repr(value)``, cut to a few dozen characters (the rest as ``...``)."""
    return _SHOWN.repr(value)


def _episode_key(episode: str | int) -> str:
    """An episode id as a key: the integer 7 and the string "7" are different episodes."""
    return f"{type(episode).__name__}:{episode}"


def _read_line(root: Path, content: str, where: str, number: int) -> FolderStep:
    """One line as a ``FolderStep`` (its files not yet read)."""
    try:
        data = jsonfile.loads(content, where)
    except ValueError as err:
        raise DataError(f"{where}: not valid JSON ({err})") from None
    if not isinstance(data, dict):
        raise DataError(f"{where}: expected a JSON object per line, found {type(data).__name__}")
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise DataError(f"{where}: unknown key {unknown[0]!r} (keys: {', '.join(KEYS)})")
    missing = [key for key in REQUIRED if key not in data]
    if missing:
        raise DataError(f"{where}: missing {', '.join(repr(key) for key in missing)}")
    episode = data["episode"]
    if isinstance(episode, bool) or not isinstance(episode, str | int) or episode == "":
        raise DataError(f"{where}: 'episode' must be a non-empty string or an integer, got {_shown(episode)}")
    step = data["step"]
    if isinstance(step, bool) or not isinstance(step, int) or not 0 <= step < MAX_STEPS:
        raise DataError(f"{where}: 'step' must be an integer in [0, {MAX_STEPS}), got {_shown(step)}")
    instruction = _instruction(data["instruction"], where)
    primitive = data.get("primitive", "pick_place")
    if primitive not in PRIMITIVES:
        raise DataError(f"{where}: 'primitive' must be one of {', '.join(PRIMITIVES)}, got {_shown(primitive)}")
    task = data.get("task")
    if task is not None and (not isinstance(task, str) or not task):
        raise DataError(f"{where}: 'task' must be a task id (see `progport tasks`), got {_shown(task)}")
    action = Action(_pose(data["pick"], "pick", where), _pose(data["place"], "place", where), primitive)
    return FolderStep(
        line=number,
        episode=episode,
        step=step,
        instruction=instruction,
        rgb=_inside(root, data["rgb"], "rgb", where),
        height=_inside(root, data["height"], "height", where),
        action=action,
        task=task,
    )


def _instruction(value: Any, where: str) -> str:
    from progport.ccg.parser import ParserConfig

    if not isinstance(value, str) or not value.strip():
        raise DataError(f"{where}: 'instruction' must be a non-empty string, got {_shown(value)}")
    problem = ParserConfig().length_problem(value)
    if problem is not None:
        raise DataError(f"{where}: 'instruction': {problem}")
    return value


def _number(value: Any, what: str, where: str) -> float:
    """A finite JSON number (not a boolean) as a float."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise DataError(f"{where}: {what} must be a number, got {_shown(value)}")
    number = float(value)
    if not math.isfinite(number):
        raise DataError(f"{where}: {what} must be finite, got {_shown(value)}")
    return number


def _pose(value: Any, name: str, where: str) -> SE2Pose:
    """``{"position": [x, y(, z)], "rotation": yaw | [qx, qy, qz, qw]}`` as an SE(2) pose in the workspace."""
    if not isinstance(value, dict):
        raise DataError(f"{where}: {name!r} must be an object with 'position' and 'rotation'")
    unknown = sorted(set(value) - set(POSE_KEYS))
    if unknown:
        raise DataError(f"{where}: {name!r} has unknown key {unknown[0]!r} (keys: {', '.join(POSE_KEYS)})")
    position = value.get("position")
    if not isinstance(position, list) or len(position) not in (2, 3):
        raise DataError(
            f"{where}: {name!r} 'position' must be [x, y] or [x, y, z] in metres, got {_shown(position)}"
        )
    coords = [_number(c, f"{name!r} position[{i}]", where) for i, c in enumerate(position)]
    x, y = coords[0], coords[1]
    if not workspace.in_workspace(x, y):
        raise DataError(
            f"{where}: {name!r} position ({x:g}, {y:g}) is outside the workspace (x {workspace.X_MIN:g}-"
            f"{workspace.X_MAX:g} m, y {workspace.Y_MIN:g}-{workspace.Y_MAX:g} m; metres, not millimetres?)"
        )
    if len(coords) == 3 and not workspace.Z_MIN <= coords[2] <= workspace.Z_MAX:
        raise DataError(
            f"{where}: {name!r} position z {coords[2]:g} is outside the workspace "
            f"(z {workspace.Z_MIN:g}-{workspace.Z_MAX:g} m above the table)"
        )
    return SE2Pose(x, y, _yaw(value.get("rotation", 0.0), name, where))


def _yaw(value: Any, name: str, where: str) -> float:
    """A yaw in radians, or the yaw of a unit quaternion [x, y, z, w] that turns about +z only."""
    if not isinstance(value, list):
        return _number(value, f"{name!r} rotation", where)
    if len(value) != 4:
        raise DataError(f"{where}: {name!r} rotation must be a yaw (radians) or a quaternion [x, y, z, w]")
    qx, qy, qz, qw = (_number(q, f"{name!r} rotation[{i}]", where) for i, q in enumerate(value))
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if abs(norm - 1.0) > 1e-3:
        raise DataError(f"{where}: {name!r} rotation quaternion has norm {norm:.4g}, not 1")
    tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy) / norm**2)))
    if tilt > MAX_TILT:
        raise DataError(
            f"{where}: {name!r} rotation tilts the z axis by {tilt:.3g} rad; give a rotation about +z "
            "(the yaw of a top-down grasp) or the yaw in radians"
        )
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


def _inside(root: Path, value: Any, key: str, where: str) -> Path:
    """``value``, a relative path inside ``root`` (no ``..``, not absolute, no link leading out), resolved."""
    if not isinstance(value, str) or not value:
        raise DataError(f"{where}: {key!r} must be a relative file path, got {_shown(value)}")
    relative = PurePosixPath(value)
    if relative.is_absolute() or ".." in relative.parts or "\\" in value:
        raise DataError(f"{where}: {key!r} {value!r} must be a path inside {root} (no '..', not absolute)")
    base = root.resolve()
    path = (base / relative).resolve()
    if base not in path.parents:
        raise DataError(f"{where}: {key!r} {value!r} leads outside {root} (a link?)")
    if not path.is_file():
        raise DataError(f"{where}: {key!r} {root / relative}: no such file")
    return path


def _check_file(kind: str, path: Path, where: str) -> str:
    """Read and check one image or height file (as an import will); returns the SHA-256 of its bytes."""
    from progport.io.atomic import sha256_file

    if kind == "rgb":
        read_image(path, where)
    else:
        read_heights(path, where)
    return sha256_file(path)


def read_image(path: Path, where: str) -> np.ndarray:
    """The (320, 160, 3) uint8 colour heightmap (``progport.io.images``: rescaled by bit depth or refused)."""
    from progport.io.images import read_rgb

    return np.asarray(read_rgb(path, (workspace.HEIGHT, workspace.WIDTH), f"{where}: rgb"))


def read_heights(path: Path, where: str) -> np.ndarray:
    """The (320, 160) heights in metres as float32; wrong dtype, shape, NaN or out-of-range values refused."""
    from progport.io.arrays import map_npy

    label = f"{where}: height {path}"
    array = map_npy(path, label, "fiu", "heights must be real numbers (metres)")
    shape = (workspace.HEIGHT, workspace.WIDTH)
    if tuple(array.shape) != shape:
        raise DataError(
            f"{label}: shape {tuple(array.shape)}, not {shape} (rows along y, columns along x, "
            f"{workspace.PIXEL_SIZE * 1000:g} mm pixels; as `progport act --depth` reads)"
        )
    heights = np.array(array, dtype=np.float64)
    if not np.isfinite(heights).all():
        raise DataError(f"{label}: {int((~np.isfinite(heights)).sum())} heights are NaN or infinite")
    low, high = float(heights.min()), float(heights.max())
    if low < -workspace.MAX_HEIGHT_M or high > MAX_STORED_HEIGHT:
        raise DataError(
            f"{label}: heights must be metres above the table, at most {MAX_STORED_HEIGHT:g} m, found "
            f"[{low:g}, {high:g}] (millimetres? divide by 1000)"
        )
    return heights.astype(np.float32)


def _episodes(steps: list[FolderStep], listing: Path) -> Iterator[FolderEpisode]:
    """Group steps by episode (first-appearance order); each numbered 0..T-1 and of one task."""
    grouped: dict[str, list[FolderStep]] = {}
    for step in steps:
        grouped.setdefault(_episode_key(step.episode), []).append(step)
    for members in grouped.values():
        ordered = sorted(members, key=lambda s: s.step)
        for expected, step in enumerate(ordered):
            if step.step != expected:
                raise DataError(
                    f"{listing} line {step.line}: episode {step.episode!r} has step {step.step} "
                    f"but no step {expected} (steps are numbered 0, 1, ... in each episode)"
                )
        tasks = {s.task for s in ordered}
        if len(tasks) > 1:
            odd = next(s for s in ordered if s.task != ordered[0].task)
            raise DataError(
                f"{listing} line {odd.line}: episode {odd.episode!r} is labelled task {odd.task!r} here "
                f"and {ordered[0].task!r} on line {ordered[0].line}"
            )
        yield FolderEpisode(ordered[0].episode, ordered[0].task, tuple(ordered))


def step_line(
    episode: str | int, step: int, instruction: str, rgb: str, height: str, action: Action, task: str
) -> str:
    """One ``episodes.jsonl`` line (what ``progport demos export`` writes)."""
    a = action

    def pose(p: SE2Pose) -> Mapping[str, Any]:
        return {"position": [p.x, p.y], "rotation": p.yaw}

    record = {
        "episode": episode, "step": step, "instruction": instruction, "rgb": rgb, "height": height,
        "pick": pose(a.pose0), "place": pose(a.pose1), "primitive": a.primitive, "task": task,
    }  # fmt: skip
    return json.dumps(record, allow_nan=False)
