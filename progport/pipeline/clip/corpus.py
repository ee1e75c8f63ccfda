"""``progport clip corpus``: generate the captioned-image corpus a small CLIP is pretrained on.

Shard i is drawn from ``default_rng(SeedSequence([seed, i]))`` alone, in a worker process that
returns its encoded bytes; this process writes it atomically and rewrites the manifest after every
finished shard. So any number of workers, and a run resumed after an interruption (finished shards
whose checksum matches are kept, the rest generated), give the same bytes as one uninterrupted run.
The folder is locked; a run asking other settings of an existing corpus is refused. A first
SIGINT/SIGTERM stops after the shard being written (a second one at once). No benchmark episode,
instruction or seed is used: only the concept inventory (``concepts``) and the sprite atlas.
"""

from __future__ import annotations

import io
import shutil
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from progport.core import limits
from progport.errors import ConfigError
from progport.io.atomic import atomic_write_bytes, atomic_write_text, sha256_file
from progport.io.lock import LOCK_FILE, folder_lock
from progport.pipeline.clip import compose, sprites
from progport.pipeline.clip.concepts import HOLE_SHARE, inventory
from progport.pipeline.clip.corpus_format import (
    CORPUS_FORMAT,
    CORPUS_VERSION,
    MANIFEST,
    SHARDS,
    CorpusItem,
    CorpusManifest,
    CorpusReader,
    ShardEntry,
    encode_shard,
    read_manifest,
    shard_checksum,
    shard_paths,
    write_encoded_shard,
)

GENERATOR_VERSION: Final = 3  # bump when an image or caption drawn from the same seed changes (2: structures, holes; 3: parts)
PREVIEW: Final = "preview.png"
_OWN_FILES: Final = frozenset({MANIFEST, SHARDS, PREVIEW, LOCK_FILE})
_BYTES_PER_PIXEL: Final = 4  # RGB and the mask, before compression (an upper bound on disk)
_CAPTION_BYTES: Final = 400  # a jsonl line, generously


class CorpusConfig(BaseModel):
    """The settings of one corpus run (validated before any work; messages name the option)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    out: Path
    n: int = 1000
    seed: int = 0
    size: int = 96
    exclude_split: Literal["test"] | None = None
    shard_size: int = 500
    workers: int = 1

    @field_validator("n")
    @classmethod
    def _n(cls, value: int) -> int:
        return _bounded("--n", value, 1, limits.MAX_CORPUS_IMAGES)

    @field_validator("seed")
    @classmethod
    def _seed(cls, value: int) -> int:
        return _bounded("--seed", value, 0, limits.MAX_SEED)

    @field_validator("size")
    @classmethod
    def _size(cls, value: int) -> int:
        return _bounded("--size", value, *limits.CORPUS_IMAGE_SIZES)

    @field_validator("shard_size")
    @classmethod
    def _shard_size(cls, value: int) -> int:
        return _bounded("--shard-size", value, 1, limits.MAX_CORPUS_SHARD)

    @field_validator("workers")
    @classmethod
    def _workers(cls, value: int) -> int:
        return _bounded("--workers", value, 1, limits.MAX_WORKERS)

    @classmethod
    def build(cls, **settings: Any) -> CorpusConfig:
        """The config of ``settings``; the first invalid one as a ``ConfigError`` naming its option."""
        try:
            return cls(**settings)
        except ValidationError as err:
            first = err.errors()[0]
            message = str(first["msg"]).removeprefix("Value error, ")
            if first["type"] == "literal_error":
                message = f"--exclude-split must be 'test' (leave out the benchmark's unseen concepts), got {first['input']!r}"
            elif not message.startswith("--"):
                message = f"--{str(first['loc'][0]).replace('_', '-')}: {message}"
            raise ConfigError(message) from None

    @property
    def planned_shards(self) -> int:
        return -(-self.n // self.shard_size)

    def shard_count(self, index: int) -> int:
        """Images in shard ``index`` (the last one may be short)."""
        return min(self.shard_size, self.n - index * self.shard_size)


def _bounded(flag: str, value: int, low: int, high: int) -> int:
    if not low <= value <= high:
        raise ValueError(f"{flag} must be in {low}..{high}, got {value}")
    return value


@dataclass(frozen=True)
class ShardJob:
    """One unit of work: everything a worker needs to draw shard ``index`` (and nothing else)."""

    atlas: Path
    exclude_split: Literal["test"] | None
    size: int
    seed: int
    index: int
    count: int


def make_shard(job: ShardJob) -> tuple[bytes, bytes]:
    """The npz and jsonl bytes of one shard, drawn from ``SeedSequence([seed, index])`` only."""
    scene = compose.Scene(sprites.load_atlas(job.atlas), inventory(job.exclude_split), job.size)
    by_kind = scene.kind_sprites()
    rng = np.random.default_rng(np.random.SeedSequence([job.seed, job.index]))
    return encode_shard([compose.compose(scene, by_kind, rng) for _ in range(job.count)])


def _generator_settings(atlas: Path) -> dict[str, Any]:
    """What shapes the images besides the seed (recorded; a resumed run must match it exactly)."""
    return {
        "version": GENERATOR_VERSION,
        "sprites": {
            "version": sprites.SPRITE_VERSION, "size": sprites.SPRITE_SIZE, "tilts": list(sprites.TILTS),
            "azimuths": list(sprites.AZIMUTHS), "fonts": list(sprites.FONTS), "sha256": sha256_file(atlas),
        },
        "object_pixels": list(compose.SIZE_RANGE), "reference_size": compose.REFERENCE_SIZE,
        "objects_per_image": [1, compose.MAX_OBJECTS], "benchmark_colour_share": compose.BENCHMARK_COLOUR_SHARE,
        "min_pixels": compose.MIN_PIXELS, "hole_share": HOLE_SHARE, "side_contrast": list(compose.SIDE_CONTRAST),
        "kind_pixels": {k.name: list(k.size) for k in inventory(None).kinds if k.size is not None},
    }  # fmt: skip


def _manifest(config: CorpusConfig, atlas: Path, shards: dict[int, ShardEntry]) -> CorpusManifest:
    chosen = inventory(config.exclude_split)
    return CorpusManifest(
        format=CORPUS_FORMAT, version=CORPUS_VERSION, seed=config.seed, n=config.n, image_size=config.size,
        exclude_split=config.exclude_split, shard_size=config.shard_size, excluded_words=chosen.excluded_words,
        colours=chosen.colours, kinds=tuple(k.name for k in chosen.kinds), generator=_generator_settings(atlas),
        shards=tuple(shards[i] for i in sorted(shards)),
    )  # fmt: skip


def check_folder(config: CorpusConfig) -> None:
    """Refuse an --out that holds something other than a corpus, before any work."""
    out = config.out
    if (out / SHARDS).exists() and not (out / SHARDS).is_dir():  # else refused mid-run: "File exists"
        raise ConfigError(f"--out {out}: {SHARDS} is a file, not the folder of a corpus's shards")
    if out.is_dir() and not (out / MANIFEST).exists():
        strangers = sorted(p.name for p in out.iterdir() if p.name not in _OWN_FILES and not p.name.startswith("."))
        if strangers:
            raise ConfigError(
                f"--out {out}: the folder holds other files ({', '.join(strangers[:3])}) and no corpus; "
                "give an empty or new folder"
            )


def check_room(config: CorpusConfig, missing: int) -> None:
    """Refuse a corpus that cannot fit: ``missing`` images on the disk of --out, a shard in memory."""
    image = config.size * config.size * _BYTES_PER_PIXEL + _CAPTION_BYTES
    needed = missing * image
    anchor = next(p for p in (config.out, *config.out.parents) if p.exists())
    free = shutil.disk_usage(anchor).free
    if needed > free:
        raise ConfigError(
            f"--n {config.n} at --size {config.size} needs up to {needed / limits.GIB:.1f} GiB in {config.out}, "
            f"its disk has {free / limits.GIB:.1f} GiB free; choose a smaller --n or --size"
        )
    atlas = 96 << 20  # the sprite atlas each worker holds (about 82 MiB)
    shard = config.shard_size * image * 4  # images, the stacked arrays, the archive, the list
    in_flight = 2 * config.workers  # results waiting in this process
    problem = limits.memory_problem(config.workers * (atlas + shard) + in_flight * shard, "this corpus run")
    if problem is not None:
        raise ConfigError(f"{problem} (fewer --workers or a smaller --shard-size)")


def _kept_shards(config: CorpusConfig, manifest: CorpusManifest) -> dict[int, ShardEntry]:
    """The shards of an earlier run's ``manifest`` whose files still match their checksum."""
    if config.out.joinpath(MANIFEST).exists():
        earlier = read_manifest(config.out)
        if earlier.settings() != manifest.settings():
            differ = [k for k, v in manifest.settings().items() if earlier.settings().get(k) != v]
            raise ConfigError(
                f"--out {config.out} holds a corpus made with other settings ({', '.join(differ)} "
                f"{'differs' if len(differ) == 1 else 'differ'}); "
                "rerun with the same settings to resume it, or give another --out"
            )
        kept = {}
        for entry in earlier.shards:
            npz_path, jsonl_path = shard_paths(config.out, entry.index)
            present = npz_path.is_file() and jsonl_path.is_file()
            if present and shard_checksum(npz_path.read_bytes(), jsonl_path.read_bytes()) == entry.sha256:
                kept[entry.index] = entry
        return kept
    return {}


@dataclass(frozen=True)
class CorpusSummary:
    """What a run did: images and shards in the folder, how many it generated, its speed and disk use."""

    out: Path
    images: int
    shards: int
    generated: int
    kept_shards: int
    seconds: float
    bytes: int

    def as_json(self) -> dict[str, Any]:
        rate = self.generated / self.seconds if self.seconds > 0 else 0.0
        return {
            "out": str(self.out), "images": self.images, "shards": self.shards, "generated": self.generated,
            "kept_shards": self.kept_shards, "seconds": round(self.seconds, 3),
            "images_per_second": round(rate, 1), "bytes": self.bytes,
        }  # fmt: skip


Progress = Callable[[int], None]  # images done so far
ProgressBar = Callable[[int], AbstractContextManager[Progress]]  # images planned -> a bar while it is open


@contextmanager
def _no_bar(total: int) -> Iterator[Progress]:
    yield lambda done: None


def generate_corpus(config: CorpusConfig, bar: ProgressBar = _no_bar) -> CorpusSummary:
    """Generate (or finish) the corpus of ``config`` in ``config.out``; see the module docstring.

    Every check (folder, settings of an earlier run, disk and memory) is done before ``bar`` opens.
    """
    check_folder(config)
    with folder_lock(config.out, "clip corpus"):
        return _generate_locked(config, bar)


def _generate_locked(config: CorpusConfig, bar: ProgressBar) -> CorpusSummary:
    from progport.runners import PoolConfig, open_pool
    from progport.signals import GracefulStop

    started = time.monotonic()
    chosen = inventory(config.exclude_split)
    atlas = sprites.atlas_file(chosen.kinds)
    empty = _manifest(config, atlas, {})
    kept = _kept_shards(config, empty)
    shards = dict(kept)

    def manifest() -> str:
        return empty.model_copy(update={"shards": tuple(shards[i] for i in sorted(shards))}).to_json()

    missing = [i for i in range(config.planned_shards) if i not in shards]
    check_room(config, sum(config.shard_count(i) for i in missing))
    atomic_write_text(config.out / MANIFEST, manifest())
    done = sum(e.count for e in shards.values())
    jobs = (
        ShardJob(atlas, config.exclude_split, config.size, config.seed, i, config.shard_count(i)) for i in missing
    )
    generated = 0
    stop = GracefulStop()
    with stop.installed(), open_pool(PoolConfig(workers=config.workers)) as pool, bar(config.n) as progress:
        progress(done)
        for job, (npz, jsonl) in pool.map(make_shard, jobs):
            with stop.protect():
                shards[job.index] = write_encoded_shard(config.out, job.index, npz, jsonl, job.count)
                atomic_write_text(config.out / MANIFEST, manifest())
            generated += job.count
            done += job.count
            progress(done)
            if stop.requested:
                break
    write_preview(config.out)
    if stop.requested:
        raise stop.interrupt()
    on_disk = sum(p.stat().st_size for p in (config.out / SHARDS).glob("*") if p.is_file())
    return CorpusSummary(
        out=config.out, images=done, shards=len(shards), generated=generated, kept_shards=len(kept),
        seconds=time.monotonic() - started, bytes=on_disk,
    )  # fmt: skip


def write_preview(out: Path, count: int = 16, columns: int = 4) -> None:
    """``OUT/preview.png``: the corpus's first ``count`` images, enlarged, each with its captions."""
    from PIL import Image, ImageDraw

    reader = CorpusReader(out)
    items: list[CorpusItem] = []
    for index in range(reader.shard_count):
        items += reader.read_shard(index)[: count - len(items)]
        if len(items) >= count:
            break
    if not items:
        return
    cell, text_h, pad = 192, 120, 6
    rows = -(-len(items) // columns)
    sheet = Image.new("RGB", (columns * (cell + pad), rows * (cell + text_h)), "white")
    draw = ImageDraw.Draw(sheet)
    for k, item in enumerate(items):
        left, top = (k % columns) * (cell + pad), (k // columns) * (cell + text_h)
        sheet.paste(Image.fromarray(item.image).resize((cell, cell), Image.Resampling.NEAREST), (left, top))
        lines = _wrapped(item.caption, 34) + [f"{i + 1}. {r.caption} ({r.pixels} px)" for i, r in enumerate(item.objects)]
        draw.multiline_text((left + 2, top + cell + 2), "\n".join(lines[:9]), fill="black", spacing=1)
    buffer = io.BytesIO()
    sheet.save(buffer, format="PNG")
    atomic_write_bytes(out / PREVIEW, buffer.getvalue())


def _wrapped(text: str, width: int) -> list[str]:
    """``text`` broken into lines of at most ``width`` characters at spaces."""
    lines: list[str] = []
    for word in text.split():
        if lines and len(lines[-1]) + 1 + len(word) <= width:
            lines[-1] += f" {word}"
        else:
            lines.append(word)
    return lines
