"""The captioned-image corpus on disk (format ``progport-clip-corpus``, version 1): shards and a manifest.

A corpus folder holds ``manifest.json`` (the settings that made it and every finished shard with its
checksum), ``shards/NNNNN.npz`` (``images`` uint8 (S, H, W, 3) and ``masks`` uint8 (S, H, W), 0 the
background and k the k-th object) and ``shards/NNNNN.jsonl`` (one line per image: its caption and one
region caption per object; an object that is a part of another, a square outline's corner, says so by
``part_of``, the index of that object in the line's list, a key older corpora do not have). A shard's ``sha256`` covers its npz bytes followed by its jsonl bytes,
so a reader refuses a damaged or edited shard instead of training on it. The npz is written with
fixed zip timestamps: the same items give the same bytes, so a corpus is byte-identical per seed.
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from progport.core import limits
from progport.errors import DataError
from progport.io import jsonfile
from progport.io.atomic import atomic_write_bytes

CORPUS_FORMAT: Final = "progport-clip-corpus"
CORPUS_VERSION: Final = 1
MANIFEST: Final = "manifest.json"
SHARDS: Final = "shards"
_ZIP_TIME: Final = (1980, 1, 1, 0, 0, 0)  # every member's timestamp: bytes independent of the clock


@dataclass(frozen=True)
class RegionCaption:
    """One object of an image: its caption ("a light violet letter Q"), colour name (None: the object's
    own colours), kind (the concept: "letter Q shape", "bowl", "red and black flashlight"; a part's:
    "tip", "lighter side"), the pixels of its instance mask and, for a part of another object (carved
    out of that object's mask), the index of that object in the image's ``objects``."""

    caption: str
    colour: str | None
    kind: str
    pixels: int
    part_of: int | None = None


@dataclass(frozen=True)
class CorpusItem:
    """One captioned image: RGB uint8 (H, W, 3), instance mask uint8 (H, W) (k: ``objects[k - 1]``)."""

    image: np.ndarray
    mask: np.ndarray
    caption: str
    objects: tuple[RegionCaption, ...]


class ShardEntry(BaseModel):
    """A finished shard in the manifest: its file number, image count and checksum."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    index: int
    count: int
    sha256: str


class CorpusManifest(BaseModel):
    """``manifest.json``: the settings that made the corpus and its finished shards (by index)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    format: Literal["progport-clip-corpus"]
    version: Literal[1]
    seed: int
    n: int
    image_size: int
    exclude_split: Literal["test"] | None
    shard_size: int
    excluded_words: tuple[str, ...]
    colours: dict[str, tuple[int, int, int]]
    kinds: tuple[str, ...]
    generator: dict[str, Any]
    shards: tuple[ShardEntry, ...]

    @model_validator(mode="after")
    def _consistent(self) -> CorpusManifest:
        """Settings ``clip corpus`` can make, and finished shards that fit them: each index once, in order,
        holding the images its index plans (a shard listed twice would be trained on and held out)."""
        high = limits.CORPUS_IMAGE_SIZES[1]
        if not 1 <= self.n <= limits.MAX_CORPUS_IMAGES:
            raise ValueError(f"n is {self.n}, not in 1..{limits.MAX_CORPUS_IMAGES}")
        if not 1 <= self.shard_size <= limits.MAX_CORPUS_SHARD:
            raise ValueError(f"shard_size is {self.shard_size}, not in 1..{limits.MAX_CORPUS_SHARD}")
        if not 1 <= self.image_size <= high:
            raise ValueError(f"image_size is {self.image_size}, not in 1..{high}")
        indices = [entry.index for entry in self.shards]
        if indices != sorted(set(indices)):
            raise ValueError(f"the shards are not each listed once in increasing order (indices {indices})")
        for entry in self.shards:
            planned = min(self.shard_size, self.n - entry.index * self.shard_size)
            if not 0 <= entry.index < self.planned_shards or entry.count != planned:
                raise ValueError(
                    f"shard {entry.index} of {entry.count} images is not one of {self.n} images in shards of "
                    f"{self.shard_size}"
                )
        return self

    @property
    def planned_shards(self) -> int:
        """Shards of the whole corpus (the last may hold fewer than ``shard_size`` images)."""
        return -(-self.n // self.shard_size)

    def settings(self) -> dict[str, Any]:
        """Everything but the finished shards: what a resumed run must match."""
        return self.model_dump(mode="json", exclude={"shards"})

    def to_json(self) -> str:
        """The manifest as written: strict JSON, indented."""
        return jsonfile.dumps(self.model_dump(mode="json"), indent=1) + "\n"


def shard_paths(directory: Path, index: int) -> tuple[Path, Path]:
    """The npz and jsonl files of shard ``index`` in corpus ``directory``."""
    stem = directory / SHARDS / f"{index:05d}"
    return stem.with_suffix(".npz"), stem.with_suffix(".jsonl")


def shard_checksum(npz: bytes, jsonl: bytes) -> str:
    """Hex SHA-256 of a shard's npz bytes followed by its jsonl bytes."""
    digest = hashlib.sha256(npz)
    digest.update(jsonl)
    return digest.hexdigest()


def encode_shard(items: Sequence[CorpusItem]) -> tuple[bytes, bytes]:
    """The npz and jsonl bytes of ``items`` (same items, same bytes); ValueError on an inconsistent item."""
    if not items:
        raise ValueError("a shard holds at least one image")
    shape = items[0].image.shape
    for item in items:
        _check_item(item, shape)
    images = np.stack([item.image for item in items])
    masks = np.stack([item.mask for item in items])
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, array in (("images", images), ("masks", masks)):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.ascontiguousarray(array), allow_pickle=False)
    lines = [json.dumps(_item_json(item), ensure_ascii=False, sort_keys=False) for item in items]
    return buffer.getvalue(), ("\n".join(lines) + "\n").encode("utf-8")


def _check_item(item: CorpusItem, shape: tuple[int, ...]) -> None:
    """Refuse an item whose arrays or region pixel counts do not match (a generator bug, not user input)."""
    if item.image.dtype != np.uint8 or item.image.shape != shape or item.image.ndim != 3 or shape[2] != 3:
        raise ValueError(f"corpus image must be uint8 {shape}, got {item.image.dtype} {item.image.shape}")
    if item.mask.dtype != np.uint8 or item.mask.shape != shape[:2]:
        raise ValueError(f"corpus mask must be uint8 {shape[:2]}, got {item.mask.dtype} {item.mask.shape}")
    counts = np.bincount(item.mask.ravel(), minlength=len(item.objects) + 1)
    if len(counts) > len(item.objects) + 1:
        raise ValueError(f"mask labels up to {len(counts) - 1} for {len(item.objects)} objects")
    for k, region in enumerate(item.objects, start=1):
        if int(counts[k]) != region.pixels:
            raise ValueError(f"object {k} ({region.caption!r}) has {counts[k]} mask pixels, says {region.pixels}")
        parent = region.part_of
        if parent is not None and not (0 <= parent < k - 1 and item.objects[parent].part_of is None):
            raise ValueError(f"object {k} ({region.caption!r}) is a part of {parent}, not an earlier whole object")


def _item_json(item: CorpusItem) -> dict[str, Any]:
    """One jsonl line of ``item`` (``part_of`` only on a part, so a whole object's line is as before)."""
    objects: list[dict[str, Any]] = []
    for r in item.objects:
        line: dict[str, Any] = {"caption": r.caption, "colour": r.colour, "kind": r.kind, "pixels": r.pixels}
        if r.part_of is not None:
            line["part_of"] = r.part_of
        objects.append(line)
    return {"caption": item.caption, "objects": objects}


def write_shard(directory: Path, index: int, items: Sequence[CorpusItem]) -> ShardEntry:
    """Write shard ``index`` of corpus ``directory`` atomically (npz, then jsonl) and return its entry.

    The manifest, written after it, is what makes the shard count: a shard file without a manifest
    entry (an interrupted run) is regenerated or checked again on resume.
    """
    npz, jsonl = encode_shard(items)
    return write_encoded_shard(directory, index, npz, jsonl, len(items))


def write_encoded_shard(directory: Path, index: int, npz: bytes, jsonl: bytes, count: int) -> ShardEntry:
    """``write_shard`` of bytes ``encode_shard`` made (in a worker process, so the writer only writes)."""
    npz_path, jsonl_path = shard_paths(directory, index)
    atomic_write_bytes(npz_path, npz)
    atomic_write_bytes(jsonl_path, jsonl)
    return ShardEntry(index=index, count=count, sha256=shard_checksum(npz, jsonl))


def read_manifest(path: Path) -> CorpusManifest:
    """The manifest of corpus folder ``path``; DataError (one line) if missing, invalid or of another format."""
    file = path / MANIFEST
    try:
        text = file.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{path}: not a progport clip corpus (no {MANIFEST})") from None
    except OSError as err:
        raise DataError(f"{file}: cannot read ({err.strerror or err})") from None
    try:
        raw = jsonfile.loads(text, str(file))
    except ValueError as err:
        raise DataError(f"{file}: not valid JSON ({err})") from None
    if not isinstance(raw, dict) or raw.get("format") != CORPUS_FORMAT:
        raise DataError(f"{file}: not a progport clip corpus manifest (format is not {CORPUS_FORMAT!r})")
    if raw.get("version") != CORPUS_VERSION:
        raise DataError(
            f"{file}: corpus format version {raw.get('version')!r}; this progport reads version {CORPUS_VERSION}"
        )
    try:
        return CorpusManifest.model_validate(raw)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(part) for part in first["loc"])
        message = str(first["msg"]).removeprefix("Value error, ")
        raise DataError(f"{file}: invalid manifest{f' at {where}' if where else ''}: {message}") from None


class CorpusReader:
    """A finished or partly finished corpus, read shard by shard (each checked against its checksum).

    Shards are addressed by position among the finished ones (``0 .. shard_count - 1``, in file
    order); once the corpus is complete that is the shard's file number.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.manifest = read_manifest(path)
        for entry in self.manifest.shards:
            for file in shard_paths(path, entry.index):
                if not file.is_file():
                    raise DataError(f"{path}: shard file {file.relative_to(path)} is missing (listed in {MANIFEST})")

    def __len__(self) -> int:
        """Images in finished shards."""
        return sum(entry.count for entry in self.manifest.shards)

    @property
    def shard_count(self) -> int:
        """Finished shards."""
        return len(self.manifest.shards)

    @property
    def complete(self) -> bool:
        """Whether every planned image is in a finished shard."""
        return len(self) == self.manifest.n

    def read_shard(self, index: int) -> list[CorpusItem]:
        """The items of the ``index``-th finished shard; DataError if its files differ from the checksum."""
        if not 0 <= index < self.shard_count:
            raise DataError(f"{self.path}: no finished shard {index} (the corpus has {self.shard_count})")
        entry = self.manifest.shards[index]
        npz_path, jsonl_path = shard_paths(self.path, entry.index)
        try:
            npz, jsonl = npz_path.read_bytes(), jsonl_path.read_bytes()
        except OSError as err:
            raise DataError(f"{self.path}: cannot read shard {entry.index} ({err.strerror or err})") from None
        if shard_checksum(npz, jsonl) != entry.sha256:
            raise DataError(
                f"{npz_path}: shard {entry.index} does not match its checksum in {MANIFEST} (damaged or edited)"
            )
        return _decode_shard(npz, jsonl, entry, self.manifest.image_size, npz_path)

    def concepts(self) -> tuple[str, ...]:
        """Every distinct region kind and colour name in the finished shards, sorted (read from the jsonl
        files alone: their checksums are checked when the shard is read)."""
        found: set[str] = set()
        for entry in self.manifest.shards:
            for line in _jsonl_lines(shard_paths(self.path, entry.index)[1]):
                for region in line["objects"]:
                    found.add(region["kind"])
                    if region["colour"] is not None:
                        found.add(region["colour"])
        return tuple(sorted(found))


def _jsonl_lines(path: Path) -> list[dict[str, Any]]:
    """The lines of a shard's jsonl file as dicts; DataError naming the file if one is not JSON."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"{path}: cannot read ({err})") from None
    try:
        return [json.loads(line) for line in text.splitlines() if line]
    except ValueError as err:
        raise DataError(f"{path}: a line is not valid JSON ({err})") from None


def _decode_shard(npz: bytes, jsonl: bytes, entry: ShardEntry, image_size: int, where: Path) -> list[CorpusItem]:
    """The items of a shard whose bytes matched their checksum."""
    with np.load(io.BytesIO(npz), allow_pickle=False) as arrays:
        images, masks = arrays["images"], arrays["masks"]
    lines = [json.loads(line) for line in jsonl.decode("utf-8").splitlines() if line]
    if not len(images) == len(masks) == len(lines) == entry.count:
        raise DataError(f"{where}: shard {entry.index} holds {len(images)} images, {len(lines)} captions, "
                        f"the manifest says {entry.count}")  # fmt: skip
    side = (len(images), image_size, image_size)
    if images.shape != (*side, 3) or masks.shape != side or images.dtype != np.uint8 or masks.dtype != np.uint8:
        raise DataError(f"{where}: shard {entry.index} holds {images.dtype} images {images.shape[1:]} and "
                        f"{masks.dtype} masks {masks.shape[1:]}, not the manifest's uint8 images of "
                        f"{image_size}x{image_size}")  # fmt: skip
    return [
        CorpusItem(
            image=image,
            mask=mask,
            caption=line["caption"],
            objects=tuple(_region(r) for r in line["objects"]),
        )
        for image, mask, line in zip(images, masks, lines, strict=True)
    ]


def _region(line: dict[str, Any]) -> RegionCaption:
    """One object of a jsonl line (``part_of`` absent in a whole object's line and in older corpora)."""
    part_of = line.get("part_of")
    return RegionCaption(
        caption=line["caption"], colour=line["colour"], kind=line["kind"], pixels=int(line["pixels"]),
        part_of=None if part_of is None else int(part_of),
    )  # fmt: skip
