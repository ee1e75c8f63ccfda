"""Episode files: one compressed ``.npz`` per oracle episode, versioned, checksummed, byte-reproducible.

Layout of ``episode-SSSSSS.npz`` (format version 2), T = number of steps:

- ``rgb`` (T+1, 320, 160, 3) uint8; ``height`` (T+1, 320, 160) uint16 in units of ``HEIGHT_SCALE`` m;
  ``segm`` (T+1, 320, 160) uint16 object ids; ``pick_target`` / ``place_target`` (T+1, 320, 160) bool
  (observation t is the state before action t; the last one is the final state);
- ``actions`` (T, 6) float64 (x0, y0, yaw0, x1, y1, yaw1); ``rewards`` (T,) float64;
- ``meta``: UTF-8 JSON (task, split, seed, format version, renderer, primitives, instructions,
  objects per observation, total reward, ``sha256`` over every array and over the rest of ``meta``;
  in version 1 files it covers the arrays only, and they are still read with that check).

Format version 3 is version 2 under CLIPort's split rule (val draws the test words). It is written
for the splits whose words that rule changed or added (val, heldout); train and test files keep
writing version 2, so their bytes did not change. A val file of version 2 or older was made when
val drew the train words: it loads with ``vocabulary == "train"`` (``Episode.vocabulary``).

Files are written atomically with fixed zip timestamps, so the same episode gives the same bytes.
The reader verifies each member's CRC-32 before parsing it, checks the layout, recomputes the
checksum and raises ``DataError`` naming the file when anything is off: no damage to the bytes gives
any other exception, and a flip that changes nothing read (zip header fields, deflate padding bits)
gives the identical episode.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from progport.core.records import Action, ObjectInfo, Observation, Privileged, SE2Pose
from progport.core.vocabulary import LEGACY_SPLIT_VOCABULARY, vocabulary_of
from progport.errors import DataError
from progport.io import jsonfile
from progport.io.atomic import atomic_open

FORMAT_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)  # version 1: the checksum covers the arrays, not the metadata
HEIGHT_SCALE = 1e-4  # metres per height unit (0.1 mm; the workspace is 0.28 m tall)
# in a folder of episodes imported from a user's recordings (``progport demos import``): what it holds;
# such a folder is never completed with simulated episodes
IMPORT_MANIFEST = "import.json"
ARRAYS = ("rgb", "height", "segm", "pick_target", "place_target", "actions", "rewards")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
DEFLATE_MAX_RATIO = 1032  # deflate expands n bytes to at most about 1032 n: bounds member sizes
DTYPES = {
    "rgb": np.uint8,
    "height": np.uint16,
    "segm": np.uint16,
    "pick_target": np.bool_,
    "place_target": np.bool_,
    "actions": np.float64,
    "rewards": np.float64,
}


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
    vocabulary: str = ""  # "train" or "test" words; "" = the split's under the current rule

    def __post_init__(self) -> None:
        if not self.vocabulary:
            object.__setattr__(self, "vocabulary", vocabulary_of(self.split))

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
        return Observation(rgb=self.rgb[t], height=self.height[t], instruction=self.instructions[t])

    def privileged(self, t: int) -> Privileged:
        """The simulator's knowledge at observation ``t`` (segmentation, objects, target masks)."""
        return Privileged(
            segm=self.segm[t],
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
        self.observations: list[tuple[Observation, Privileged]] = []
        self.actions: list[Action] = []
        self.rewards: list[float] = []

    def observe(self, state: tuple[Observation, Privileged]) -> None:
        """Record a state (the first after reset, then one after each action)."""
        self.observations.append(state)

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

        public = [o for o, _ in obs]
        private = [p for _, p in obs]

        def stack(records: list[Any], name: str) -> np.ndarray:
            return np.stack([np.asarray(getattr(record, name)) for record in records])

        return Episode(
            task=self.task,
            split=self.split,
            seed=self.seed,
            renderer=self.renderer,
            rgb=stack(public, "rgb"),
            height=stack(public, "height"),
            segm=stack(private, "segm"),
            pick_target=stack(private, "pick_target").astype(bool),
            place_target=stack(private, "place_target").astype(bool),
            actions=np.array(
                [[*a.pose0.as_tuple(), *a.pose1.as_tuple()] for a in self.actions], dtype=np.float64
            ).reshape(-1, 6),
            rewards=np.asarray(self.rewards, dtype=np.float64),
            primitives=tuple(a.primitive for a in self.actions),
            instructions=tuple(o.instruction for o, _ in obs),
            objects=tuple(p.objects for _, p in obs),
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


def _digest(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any] | None = None) -> str:
    """SHA-256 over the arrays and (format version 2 on) the metadata without its ``sha256`` entry."""
    h = hashlib.sha256()
    for name in ARRAYS:
        arr = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{arr.dtype.str}:{arr.shape};".encode())
        h.update(arr.tobytes())
    if meta is not None:
        rest = {key: value for key, value in meta.items() if key != "sha256"}
        h.update(b"meta:")
        h.update(json.dumps(rest, sort_keys=True).encode())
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
        "format_version": written_version(episode.split, episode.vocabulary),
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
    }
    meta["sha256"] = _digest(arrays, meta)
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


def _read_npy(raw: bytes, member: str) -> np.ndarray:
    """Parse one ``.npy`` member (already CRC-checked); the header must describe exactly the payload."""
    buffer = io.BytesIO(raw)
    version = np.lib.format.read_magic(buffer)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(buffer)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(buffer)
    else:
        raise ValueError(f"{member}: unsupported .npy version {version}")
    if dtype.hasobject:
        raise ValueError(f"{member}: object arrays are not allowed")
    count = math.prod(shape)
    if count * dtype.itemsize != len(raw) - buffer.tell():
        payload = len(raw) - buffer.tell()
        raise ValueError(f"{member}: header says {shape} {dtype}, payload has {payload} bytes")
    flat = np.frombuffer(raw, dtype=dtype, count=count, offset=buffer.tell())
    return flat.reshape(shape, order="F" if fortran else "C").copy()


def _read_members(where: str) -> tuple[dict[str, np.ndarray], Any]:
    """The arrays and the parsed ``meta`` JSON of an episode file, every member CRC-verified."""
    with zipfile.ZipFile(where) as zf:
        infos = {info.filename: info for info in zf.infolist()}
        missing = [n for n in (*ARRAYS, "meta") if f"{n}.npy" not in infos]
        if missing:
            raise DataError(f"{where}: not a progport episode (missing {', '.join(missing)})")
        members: dict[str, np.ndarray] = {}
        for name in (*ARRAYS, "meta"):
            info = infos[f"{name}.npy"]
            if info.file_size > DEFLATE_MAX_RATIO * info.compress_size + 1024:
                raise ValueError(f"{name}.npy claims {info.file_size} bytes from {info.compress_size}")
            members[name] = _read_npy(zf.read(info), f"{name}.npy")  # read() checks the CRC-32
    meta_bytes = members.pop("meta")
    if meta_bytes.dtype != np.uint8 or meta_bytes.ndim != 1:
        raise ValueError(f"meta.npy is {meta_bytes.dtype} {meta_bytes.shape}, not UTF-8 bytes")
    return members, jsonfile.loads(meta_bytes.tobytes().decode("utf-8"), f"{where}: meta.npy")


def _check_layout(arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> str | None:
    """What is wrong with the arrays' dtypes and shapes and the per-step metadata lengths (None if nothing)."""
    for name, dtype in DTYPES.items():
        if arrays[name].dtype != dtype:
            return f"{name} is {arrays[name].dtype}, not {np.dtype(dtype)}"
    frames = arrays["rgb"].shape[0] if arrays["rgb"].ndim == 4 else -1
    if frames < 1 or arrays["rgb"].shape[3] != 3:
        return f"rgb has shape {arrays['rgb'].shape}, not (T+1, H, W, 3)"
    image = arrays["rgb"].shape[:3]
    for name in ("height", "segm", "pick_target", "place_target"):
        if arrays[name].shape != image:
            return f"{name} has shape {arrays[name].shape}, not {image}"
    steps = frames - 1
    if arrays["actions"].shape != (steps, 6) or arrays["rewards"].shape != (steps,):
        return f"actions {arrays['actions'].shape} / rewards {arrays['rewards'].shape} do not fit {frames} frames"
    for key, length in (("primitives", steps), ("instructions", frames), ("objects", frames)):
        if not isinstance(meta.get(key), list) or len(meta[key]) != length:
            return f"meta {key!r} is not a list of {length}"
    return None


def written_version(split: str, vocabulary: str | None = None) -> int:
    """The format version a file of ``split`` is written with: 3 where CLIPort's split rule changed the
    split's words or added the split (val, heldout), else 2 (train and test keep their bytes; so does
    an old val episode that drew the train words, whose version 2 says so)."""
    current = vocabulary_of(split)
    if vocabulary not in (None, current) or LEGACY_SPLIT_VOCABULARY.get(split) == current:
        return 2
    return FORMAT_VERSION


def stored_vocabulary(split: str, version: int) -> str:
    """The words a file of ``split`` and format ``version`` drew from (versions 1-2: the old rule)."""
    if version < 3:
        return LEGACY_SPLIT_VOCABULARY.get(split, vocabulary_of(split))
    return vocabulary_of(split)


def load_episode(path: str | os.PathLike[str]) -> Episode:
    """Read and verify an episode file; DataError (naming the file) if it is truncated, corrupt or too new."""
    where = os.fspath(path)
    try:
        arrays, meta = _read_members(where)
    except DataError:
        raise
    except FileNotFoundError:
        raise DataError(f"{where}: episode file does not exist") from None
    except Exception as err:  # any failure to decode these bytes is damage to the file
        # (zipfile alone raises BadZipFile, NotImplementedError, RuntimeError, EOFError, struct and
        # zlib errors; numpy's header parser tokenize.TokenError, SyntaxError, ValueError)
        raise DataError(f"{where}: truncated or corrupt episode file ({type(err).__name__}: {err})") from None
    if not isinstance(meta, dict):
        raise DataError(f"{where}: corrupt episode file (its metadata is not a JSON object)")
    version = meta.get("format_version")
    if version not in READABLE_VERSIONS:
        raise DataError(
            f"{where}: episode format version {version!r} is not supported (this progport reads "
            f"{', '.join(map(str, READABLE_VERSIONS))})"
        )
    if meta.get("sha256") != _digest(arrays, meta if version >= 2 else None):
        raise DataError(f"{where}: checksum mismatch (the file was modified or damaged)")
    problem = _check_layout(arrays, meta)
    if problem is not None:
        raise DataError(f"{where}: malformed episode file ({problem})")
    try:
        scale = float(meta.get("height_scale", HEIGHT_SCALE))
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"height_scale {scale} is not a positive number")
        objects = tuple({int(d["id"]): _info_from(d) for d in frame} for frame in meta["objects"])
        extra = meta.get("extra", {})
        if not isinstance(extra, dict):
            raise TypeError("extra is not a JSON object")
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
            primitives=tuple(str(p) for p in meta["primitives"]),
            instructions=tuple(str(i) for i in meta["instructions"]),
            objects=objects,
            extra=extra,
            vocabulary=stored_vocabulary(str(meta["split"]), int(version)),
        )
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise DataError(f"{where}: malformed episode metadata ({type(err).__name__}: {err})") from None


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
