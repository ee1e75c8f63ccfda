"""Episode files: one compressed ``.npz`` per oracle episode, versioned, checksummed, byte-reproducible.

Layout of ``episode-SSSSSS.npz`` (format version 1), T = number of steps:

- ``rgb`` (T+1, 320, 160, 3) uint8; ``height`` (T+1, 320, 160) uint16 in units of ``HEIGHT_SCALE`` m;
  ``segm`` (T+1, 320, 160) uint16 object ids; ``pick_target`` / ``place_target`` (T+1, 320, 160) bool
  (observation t is the state before action t; the last one is the final state);
- ``actions`` (T, 6) float64 (x0, y0, yaw0, x1, y1, yaw1); ``rewards`` (T,) float64;
- ``meta``: UTF-8 JSON (task, split, seed, format version, renderer, primitives, instructions,
  objects per observation, total reward, ``sha256`` over every other array).

Files are written atomically with fixed zip timestamps, so the same episode gives the same bytes.
The reader recomputes the checksum and raises ``DataError`` naming the file when anything is off.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import struct
import zipfile
import zlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from progport.errors import DataError
from progport.io.atomic import atomic_open
from progport.tasks.records import Action, ObjectInfo, Observation, SE2Pose

FORMAT_VERSION = 1
HEIGHT_SCALE = 1e-4  # metres per height unit (0.1 mm; the workspace is 0.28 m tall)
ARRAYS = ("rgb", "height", "segm", "pick_target", "place_target", "actions", "rewards")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass(frozen=True)
class Episode:
    """A recorded oracle episode (observations 0..T, actions and rewards 0..T-1)."""

    task: str
    split: str
    seed: int
    renderer: str
    rgb: np.ndarray
    height: np.ndarray
    segm: np.ndarray
    pick_target: np.ndarray
    place_target: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    primitives: tuple[str, ...]
    instructions: tuple[str, ...]
    objects: tuple[Mapping[int, ObjectInfo], ...]
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Number of actions."""
        return int(self.actions.shape[0])

    @property
    def total_reward(self) -> float:
        """Sum of the step rewards (the episode's score in [0, 1])."""
        return float(self.rewards.sum())

    def observation(self, t: int) -> Observation:
        """Observation ``t`` (0 <= t <= steps) as the env produced it (height dequantised)."""
        return Observation(
            rgb=self.rgb[t],
            height=self.height[t],
            segm=self.segm[t],
            instruction=self.instructions[t],
            objects=self.objects[t],
            pick_target=self.pick_target[t],
            place_target=self.place_target[t],
        )

    def action(self, t: int) -> Action:
        """Action ``t`` (0 <= t < steps)."""
        a = self.actions[t]
        return Action(SE2Pose(*map(float, a[:3])), SE2Pose(*map(float, a[3:])), self.primitives[t])  # type: ignore[arg-type]


class EpisodeRecorder:
    """Collects observations, actions and rewards of one episode while it runs."""

    def __init__(self, task: str, split: str, seed: int, renderer: str) -> None:
        self.task, self.split, self.seed, self.renderer = task, split, seed, renderer
        self.observations: list[Observation] = []
        self.actions: list[Action] = []
        self.rewards: list[float] = []

    def observe(self, obs: Observation) -> None:
        """Record an observation (the first after reset, then one after each action)."""
        self.observations.append(obs)

    def act(self, action: Action, reward: float) -> None:
        """Record an action and the reward it earned."""
        self.actions.append(action)
        self.rewards.append(float(reward))

    def episode(self) -> Episode:
        """The finished episode (one more observation than actions)."""
        obs = self.observations
        if len(obs) != len(self.actions) + 1:
            raise DataError(
                f"episode {self.task}/{self.seed}: {len(obs)} observations for {len(self.actions)} actions"
            )

        def stack(name: str) -> np.ndarray:
            return np.stack([np.asarray(getattr(o, name)) for o in obs])

        return Episode(
            task=self.task,
            split=self.split,
            seed=self.seed,
            renderer=self.renderer,
            rgb=stack("rgb"),
            height=stack("height"),
            segm=stack("segm"),
            pick_target=stack("pick_target").astype(bool),
            place_target=stack("place_target").astype(bool),
            actions=np.array(
                [[*a.pose0.as_tuple(), *a.pose1.as_tuple()] for a in self.actions], dtype=np.float64
            ).reshape(-1, 6),
            rewards=np.asarray(self.rewards, dtype=np.float64),
            primitives=tuple(a.primitive for a in self.actions),
            instructions=tuple(o.instruction for o in obs),
            objects=tuple(o.objects for o in obs),
        )


def _info_json(info: ObjectInfo) -> dict[str, Any]:
    data = asdict(info)
    data["concepts"] = sorted(info.concepts)
    return data


def _info_from(data: Mapping[str, Any]) -> ObjectInfo:
    return ObjectInfo(
        id=int(data["id"]),
        name=str(data["name"]),
        category=str(data["category"]),
        concepts=frozenset(data["concepts"]),
        color=data.get("color"),
        shape=data.get("shape"),
        size=tuple(data["size"]),
        pose=tuple(data["pose"]),
        goal=data.get("goal"),
        virtual=bool(data.get("virtual", False)),
    )


def _digest(arrays: Mapping[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in ARRAYS:
        arr = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{arr.dtype.str}:{arr.shape};".encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def encode(episode: Episode) -> bytes:
    """The episode as ``.npz`` bytes (deterministic: fixed member order and timestamps)."""
    segm = episode.segm
    if segm.size and (segm.min() < 0 or segm.max() > np.iinfo(np.uint16).max):
        raise DataError(f"episode {episode.task}/{episode.seed}: segmentation ids do not fit uint16")
    arrays: dict[str, np.ndarray] = {
        "rgb": episode.rgb.astype(np.uint8),
        "height": np.clip(np.round(episode.height / HEIGHT_SCALE), 0, np.iinfo(np.uint16).max).astype(
            np.uint16
        ),
        "segm": segm.astype(np.uint16),
        "pick_target": episode.pick_target.astype(bool),
        "place_target": episode.place_target.astype(bool),
        "actions": episode.actions.astype(np.float64),
        "rewards": episode.rewards.astype(np.float64),
    }
    meta = {
        "format_version": FORMAT_VERSION,
        "task": episode.task,
        "split": episode.split,
        "seed": episode.seed,
        "renderer": episode.renderer,
        "height_scale": HEIGHT_SCALE,
        "primitives": list(episode.primitives),
        "instructions": list(episode.instructions),
        "objects": [[_info_json(info) for _, info in sorted(objs.items())] for objs in episode.objects],
        "total_reward": episode.total_reward,
        "steps": episode.steps,
        "extra": dict(episode.extra),
        "sha256": _digest(arrays),
    }
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for name in (*ARRAYS, "meta"):
            if name == "meta":
                arr = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
            else:
                arr = np.ascontiguousarray(arrays[name])
            member = io.BytesIO()
            np.lib.format.write_array(member, arr, allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, member.getvalue())
    return buffer.getvalue()


def save_episode(path: str | os.PathLike[str], episode: Episode) -> None:
    """Write ``episode`` to ``path`` atomically."""
    with atomic_open(path) as handle:
        handle.write(encode(episode))


def load_episode(path: str | os.PathLike[str]) -> Episode:
    """Read and verify an episode file; DataError (naming the file) if it is truncated, corrupt or too new."""
    where = os.fspath(path)
    try:
        with np.load(where, allow_pickle=False) as data:
            missing = [n for n in (*ARRAYS, "meta") if n not in data.files]
            if missing:
                raise DataError(f"{where}: not a progport episode (missing {', '.join(missing)})")
            arrays = {name: data[name] for name in ARRAYS}
            meta = json.loads(bytes(data["meta"]).decode("utf-8"))
    except DataError:
        raise
    except FileNotFoundError:
        raise DataError(f"{where}: episode file does not exist") from None
    except (
        OSError,
        ValueError,
        EOFError,
        zipfile.BadZipFile,
        KeyError,
        UnicodeDecodeError,
        zlib.error,
        struct.error,
    ) as err:
        raise DataError(f"{where}: truncated or corrupt episode file ({type(err).__name__}: {err})") from None
    version = meta.get("format_version")
    if version != FORMAT_VERSION:
        raise DataError(
            f"{where}: episode format version {version!r} is not supported (this progport reads {FORMAT_VERSION})"
        )
    if meta.get("sha256") != _digest(arrays):
        raise DataError(f"{where}: checksum mismatch (the file was modified or damaged)")
    scale = float(meta.get("height_scale", HEIGHT_SCALE))
    objects = tuple({int(d["id"]): _info_from(d) for d in frame} for frame in meta["objects"])
    return Episode(
        task=str(meta["task"]),
        split=str(meta["split"]),
        seed=int(meta["seed"]),
        renderer=str(meta.get("renderer", "fast")),
        rgb=arrays["rgb"],
        height=arrays["height"].astype(np.float32) * np.float32(scale),
        segm=arrays["segm"].astype(np.int32),
        pick_target=arrays["pick_target"],
        place_target=arrays["place_target"],
        actions=arrays["actions"],
        rewards=arrays["rewards"],
        primitives=tuple(meta["primitives"]),
        instructions=tuple(meta["instructions"]),
        objects=objects,
        extra=meta.get("extra", {}),
    )


def episode_name(seed: int) -> str:
    """File name of the episode of ``seed`` inside a dataset folder."""
    return f"episode-{seed:06d}.npz"


class Dataset(Sequence[Episode]):
    """The episodes of one dataset folder (``progport demos`` output), sorted by seed, loaded lazily."""

    def __init__(self, folder: str | os.PathLike[str]) -> None:
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise DataError(f"{self.folder}: dataset folder does not exist")
        self.files = sorted(self.folder.glob("episode-*.npz"))

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, index: int) -> Episode:  # type: ignore[override]
        return load_episode(self.files[index])

    def __iter__(self) -> Iterator[Episode]:
        for path in self.files:
            yield load_episode(path)
