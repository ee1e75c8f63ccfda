"""``progport clip pretrain``: a captioned-image corpus -> the stand-in CLIP, resumable, in one locked folder.

The corpus is read whole into memory (checked against the memory budget first); its last
``holdout`` shards are kept out of training for ``clip.evaluate``. Batch ``i`` is drawn from
``default_rng([seed, i])`` alone, so an interrupted and resumed run sees the same batches as an
uninterrupted one. Region captions are wrapped in MaskCLIP's own prompt templates (as they will be
at test time), and each image's background is a region captioned "background" or "table" (the
concepts MaskCLIP scores every pixel against). An image with parts (a square outline's corners carved
out of it) is shown with them half the time and otherwise with each part given back to its object;
a caption true of an object is never a part's negative.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Final

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from progport.backends.grounding.maskclip.pretraining.presets import PRESETS
from progport.backends.grounding.maskclip.pretraining.trainer import PretrainSettings
from progport.backends.options import validation_message
from progport.core.limits import memory_problem
from progport.errors import ConfigError, DataError
from progport.pipeline.clip.concepts import PART_CATEGORIES
from progport.pipeline.clip.corpus_format import CorpusItem, CorpusReader, RegionCaption

Log = Callable[[str], None]
CONFIG_FILE: Final = "clip-config.json"
BACKGROUND_CAPTIONS: Final = ("background", "table")
RAW_CAPTION_SHARE: Final = 0.25  # region captions used as they are, without a prompt template
ARTICLES: Final = ("a ", "an ", "the ")
GENERIC_SHARE: Final = 0.2  # object regions captioned by a category word instead ("shape", "letter")
PART_SHARE: Final = 0.5  # images with parts shown parted (else every part folded back into its object)
GEOMETRIC: Final = frozenset(
    ("triangle", "square", "plus", "diamond", "pentagon", "rectangle", "flower", "star", "circle", "ring",
     "hexagon", "heart")
)  # fmt: skip
BYTES_PER_PIXEL: Final = 3 + 1 + 4 * 3 + 8  # image, mask, one float image and a long mask of a batch copy
# the options of the settings a resume must keep, as typed (a setting without an option: its field name)
RESUME_FLAGS: Final = {"corpus": "--corpus", "holdout": "--holdout", "preset": "--model", "batch_size": "--batch",
                       "learning_rate": "--lr", "region_weight": "--region-weight", "patch_weight": "--patch-weight",
                       "seed": "--seed"}  # fmt: skip


class ClipPretrainRunConfig(BaseModel):
    """The whole configuration of one pretraining run (saved as ``RUN/clip-config.json``): where the data
    and the run live, and the trainer's ``PretrainSettings`` (architecture and optimisation)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    corpus: Path
    out: Path
    settings: PretrainSettings = Field(default_factory=PretrainSettings)
    holdout: int = Field(default=1, ge=1, le=1000)  # last shards kept for evaluation
    device: str = "cpu"
    resume: bool = False
    half: bool = False  # export model.safetensors in float16 (the shipped file)

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as error:
            raise ConfigError(
                validation_message(error, ClipPretrainRunConfig, "invalid clip pretrain settings")
            ) from None

    @model_validator(mode="after")
    def _known_preset(self) -> ClipPretrainRunConfig:
        PRESETS.get(self.settings.preset)
        return self


@dataclass(frozen=True)
class CorpusData:
    """A corpus in memory: images (N, H, W, 3) uint8, masks (N, H, W) uint8 and each image's captions."""

    images: np.ndarray
    masks: np.ndarray
    items: tuple[CorpusItem, ...]  # captions and regions (their arrays are the rows above)
    digest: str  # SHA-256 over the shards' checksums: which corpus a model was trained on


def check_corpus(config: ClipPretrainRunConfig) -> CorpusReader:
    """The corpus reader, after refusing a corpus too small to hold out ``holdout`` shards, or too big."""
    reader = CorpusReader(config.corpus)  # reads and checks the manifest once
    manifest = reader.manifest
    if reader.shard_count <= config.holdout:
        raise ConfigError(
            f"{config.corpus}: {reader.shard_count} finished shard(s), and --holdout keeps {config.holdout} for "
            "evaluation: generate more (progport clip corpus) or lower --holdout"
        )
    if config.settings.batch_size > len(reader) - config.holdout * manifest.shard_size:
        raise ConfigError(f"--batch {config.settings.batch_size} is more than the corpus's training images")
    corpus = len(reader) * manifest.image_size**2 * BYTES_PER_PIXEL
    settings = config.settings
    steps = PRESETS.get(settings.preset).training_bytes(settings.batch_size, manifest.image_size)
    problem = memory_problem(
        corpus + steps, f"reading corpus {config.corpus} and training {settings.preset} at --batch {settings.batch_size}"
    )
    if problem is not None:
        raise ConfigError(problem)
    return reader


def load_corpus(reader: CorpusReader, shards: range) -> CorpusData:
    """The items of ``shards`` (positions among the finished ones) in one pair of arrays, filled shard by
    shard: each item's image and mask are rows of them, so the images are held once (stacking the items
    after reading them all kept every shard's arrays alive beside the stack: twice the images)."""
    entries = [reader.manifest.shards[i] for i in shards]
    side = reader.manifest.image_size
    total = sum(entry.count for entry in entries)
    images = np.empty((total, side, side, 3), np.uint8)
    masks = np.empty((total, side, side), np.uint8)
    items: list[CorpusItem] = []
    for index in shards:
        for item in reader.read_shard(index):  # checked: the manifest's count and image size
            row = len(items)
            images[row], masks[row] = item.image, item.mask
            items.append(replace(item, image=images[row], mask=masks[row]))
    digest = hashlib.sha256("".join(entry.sha256 for entry in entries).encode()).hexdigest()
    return CorpusData(images, masks, tuple(items), digest)


def region_text(caption: str, rng: np.random.Generator, templates: tuple[str, ...]) -> str:
    """A region caption as the text tower sees it: as written, or in one of MaskCLIP's prompt templates."""
    if rng.random() < RAW_CAPTION_SHARE:
        return caption
    bare = caption
    for article in ARTICLES:
        if bare.lower().startswith(article):
            bare = bare[len(article) :]
            break
    return templates[int(rng.integers(len(templates)))].format(bare)


@dataclass(frozen=True)
class RegionLabel:
    """What a distinct region caption says: its kind, and its colour if the caption names it."""

    kind: str
    colour: str | None


def names_colour(caption: str, colour: str | None) -> str | None:
    """``colour`` if the caption says it (then it is false of other colours), else None."""
    return colour if colour is not None and colour.lower() in caption.lower() else None


def categories(kind: str) -> tuple[str, ...]:
    """The category words true of every object of ``kind``: the benchmark's programs ground "shape" and
    "letter" on their own (``filter(filter(scene(), shape), letter)``), so the stand-in must know them."""
    if kind == "background":
        return ()
    if kind in PART_CATEGORIES:  # "side" of either half of a stand; not "object" of a tip
        return PART_CATEGORIES[kind]
    if kind.startswith("letter "):
        return ("shape", "letter", "object")
    if kind.startswith("digit "):
        return ("shape", "digit", "number", "object")
    if kind in GEOMETRIC:
        return ("shape", "object")
    return ("object",)


def also_true(label: RegionLabel, kind: str, colour: str | None) -> bool:
    """Whether a caption with ``label`` is true of a region of ``kind`` and ``colour``."""
    fits = label.kind == kind or label.kind in categories(kind)
    return fits and (label.colour is None or label.colour == colour)


def folded(objects: tuple[RegionCaption, ...], mask: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """``mask`` with every part's pixels given back to its object, and each object's pixels then (a
    part's: 0)."""
    home = np.arange(len(objects) + 1, dtype=mask.dtype)
    pixels = [r.pixels for r in objects]
    for k, region in enumerate(objects, start=1):
        if region.part_of is not None:
            home[k] = region.part_of + 1
            pixels[region.part_of] += region.pixels
            pixels[k - 1] = 0
    return home[mask], pixels


def augment(image: np.ndarray, mask: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random quarter-turn and flip of an image and its mask (captions say nothing of directions)."""
    turns, flip = int(rng.integers(4)), bool(rng.integers(2))
    image, mask = np.rot90(image, turns), np.rot90(mask, turns)
    if flip:
        image, mask = image[:, ::-1], mask[:, ::-1]
    return image, mask


class CorpusBatches:
    """Batch ``i`` of a run: images drawn with ``default_rng([seed, i])``, augmented, with their regions."""

    def __init__(self, data: CorpusData, seed: int, batch_size: int, tokenizer: Any, templates: tuple[str, ...]):
        self.data, self.seed, self.batch_size = data, seed, batch_size
        self.tokenizer, self.templates = tokenizer, templates

    def __call__(self, iteration: int) -> Any:
        import torch
        from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD

        from progport.backends.grounding.maskclip.pretraining.losses import Regions
        from progport.backends.grounding.maskclip.pretraining.trainer import PretrainBatch

        rng = np.random.default_rng([self.seed, iteration])
        chosen = rng.choice(len(self.data.items), size=self.batch_size, replace=False)
        images, masks, captions = [], [], []
        texts: dict[str, int] = {}
        labels: list[RegionLabel] = []
        # image, object id, caption, kind, colour, and a part's object (its kind and colour)
        owners: list[tuple[int, int, int, str, str | None, tuple[str, str | None] | None]] = []
        for b, index in enumerate(chosen):
            item = self.data.items[int(index)]
            image, mask = augment(self.data.images[index], self.data.masks[index], rng)
            sizes = [r.pixels for r in item.objects]
            if any(r.part_of is not None for r in item.objects) and rng.random() >= PART_SHARE:
                mask, sizes = folded(item.objects, mask)
            images.append(image)
            masks.append(mask)
            captions.append(item.caption)
            background = BACKGROUND_CAPTIONS[int(rng.integers(len(BACKGROUND_CAPTIONS)))]
            whole = [None if r.part_of is None else item.objects[r.part_of] for r in item.objects]
            present = [(0, background, "background", None, None)] + [
                (k, r.caption, r.kind, r.colour, None if w is None else (w.kind, w.colour))
                for k, (r, w, size) in enumerate(zip(item.objects, whole, sizes, strict=True), start=1)
                if size
            ]
            for object_id, caption, kind, colour, of in present:
                generic = categories(kind)
                label = RegionLabel(kind, names_colour(caption, colour))
                if generic and rng.random() < GENERIC_SHARE:
                    caption = generic[int(rng.integers(len(generic)))]
                    label = RegionLabel(caption, None)
                text = region_text(caption, rng, self.templates)
                if text not in texts:
                    texts[text] = len(texts)
                    labels.append(label)
                owners.append((b, object_id, texts[text], kind, colour, of))
        allowed = np.ones((len(owners), len(texts)), dtype=bool)
        for r, (_, _, target, kind, colour, of) in enumerate(owners):
            for c, label in enumerate(labels):
                if c != target and (also_true(label, kind, colour) or (of is not None and also_true(label, *of))):
                    allowed[r, c] = False
        pixels = torch.from_numpy(np.ascontiguousarray(np.stack(images))).permute(0, 3, 1, 2).float() / 255.0
        mean = torch.tensor(OPENAI_DATASET_MEAN).view(1, 3, 1, 1)
        std = torch.tensor(OPENAI_DATASET_STD).view(1, 3, 1, 1)
        regions = Regions(
            image=torch.tensor([o[0] for o in owners]),
            object_id=torch.tensor([o[1] for o in owners]),
            caption=torch.tensor([o[2] for o in owners]),
            allowed=torch.from_numpy(allowed),
        )
        return PretrainBatch(
            images=(pixels - mean) / std,
            masks=torch.from_numpy(np.ascontiguousarray(np.stack(masks)).astype(np.int64)),
            captions=self.tokenizer(captions),
            region_captions=self.tokenizer(list(texts)),
            regions=regions,
        )


def check_pretrain_folder(config: ClipPretrainRunConfig) -> None:
    """Refuse a new run into a folder that holds one, or a resume of nothing, before any work."""
    from progport.backends import sealed
    from progport.backends.device import resolve_device
    from progport.backends.grounding.maskclip.pretraining.trainer import FORMAT, STATE_FILE
    from progport.pipeline.clip.corpus_format import MANIFEST
    from progport.pipeline.training.run import check_state_file

    if (config.out / MANIFEST).exists() or config.out.resolve() == config.corpus.resolve():
        raise ConfigError(f"--out {config.out} is a corpus folder; give the run a folder of its own")
    state = config.out / STATE_FILE
    form = sealed.file_format(state) if state.is_file() else FORMAT
    if form not in (FORMAT, None):  # None: unreadable, which the resume's reader names
        raise ConfigError(f"--out {config.out} holds another kind of run ({state.name} is {form}); choose another --out")
    check_state_file(config.out / STATE_FILE, config.resume, "a clip pretraining run")
    resolve_device(config.device)  # an unknown or absent device, before the corpus is read
    if config.resume:
        check_resume(config)


def check_resume(config: ClipPretrainRunConfig) -> None:
    """Refuse, before the corpus is read, a resume with other settings than the run's ``clip-config.json``
    (each named with both values) or with fewer ``--iters`` than the run has done (``progport train``
    refuses that too: it cannot be trained back)."""
    from progport.backends import sealed
    from progport.backends.grounding.maskclip.pretraining.trainer import FORMAT, STATE_FILE

    saved_file = config.out / CONFIG_FILE
    if saved_file.is_file():  # absent: the state's own check (after the corpus is read) still holds
        changed = [f"{RESUME_FLAGS.get(key, key)} {_shown(was)} (not {_shown(now)})"
                   for key, was, now in changed_settings(read_run_config(saved_file), config)]  # fmt: skip
        if changed:
            raise ConfigError(
                f"--resume: {config.out} was trained with {' and '.join(changed)}; start a new --out instead"
            )
    state = config.out / STATE_FILE
    done = sealed.read_header(state, FORMAT, "training-state").get("iteration")
    if not isinstance(done, int) or isinstance(done, bool) or done < 0:
        raise DataError(f"{state}: header field 'iteration' must be a whole number, not {str(done)[:40]}")
    if done > config.settings.iterations:
        raise ConfigError(
            f"--resume: {config.out} has done {done} iterations, more than --iters {config.settings.iterations} "
            f"(give --iters {done} or more)"
        )


def read_run_config(path: Path) -> dict[str, Any]:
    """A run's saved ``clip-config.json`` as JSON (checked only for shape: it is compared, not used)."""
    from progport.io import jsonfile

    try:
        saved = jsonfile.loads(path.read_text(encoding="utf-8"), str(path))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise DataError(f"{path}: not a readable run configuration ({err})") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("settings"), dict):
        raise DataError(f"{path}: not a clip pretrain run configuration (no settings object)")
    return saved


def changed_settings(saved: dict[str, Any], config: ClipPretrainRunConfig) -> list[tuple[str, Any, Any]]:
    """(name, saved value, requested value) of each setting a resume must keep that differs from the run's
    (a run may go on for other iterations, on another device, exported in another precision)."""
    from progport.backends.grounding.maskclip.pretraining.trainer import comparable

    was = {"corpus": str(saved.get("corpus")), "holdout": saved.get("holdout", 1),
           **comparable(saved["settings"])}  # fmt: skip
    now = {"corpus": str(config.corpus), "holdout": config.holdout,
           **comparable(config.settings.model_dump(mode="json"))}  # fmt: skip
    return [(key, was.get(key), now.get(key)) for key in now if was.get(key) != now.get(key)]


def _shown(value: Any) -> str:
    """A setting's value as typed on the command line (strings bare, numbers as JSON writes them)."""
    return value if isinstance(value, str) else json.dumps(value)


def pretrain_run(config: ClipPretrainRunConfig, log: Log, progress: bool = True) -> dict[str, Any]:
    """Check, lock the run folder, load the corpus, train and export; returns the run summary."""
    from progport.io.lock import folder_lock

    check_pretrain_folder(config)
    reader = check_corpus(config)
    with folder_lock(config.out, "clip pretrain"):
        check_pretrain_folder(config)
        return _pretrain_locked(config, reader, log, progress)


def _pretrain_locked(
    config: ClipPretrainRunConfig, reader: CorpusReader, log: Log, progress: bool
) -> dict[str, Any]:
    import open_clip
    import torch

    from progport.backends.grounding.maskclip.pretraining.trainer import ClipPretrainer
    from progport.backends.grounding.maskclip.prompts import TEMPLATE_SETS
    from progport.io.atomic import atomic_write_text

    train_shards = range(reader.shard_count - config.holdout)
    data = load_corpus(reader, train_shards)
    log(f"corpus: {len(data.items)} training images from {len(train_shards)} shards "
        f"({reader.shard_count - len(train_shards)} held out)")  # fmt: skip
    settings = config.settings
    image_size = reader.manifest.image_size
    context = int(settings.architecture(image_size)["text_cfg"]["context_length"])
    batches = CorpusBatches(
        data, settings.seed, settings.batch_size, open_clip.SimpleTokenizer(context_length=context),
        TEMPLATE_SETS.get("maskclip85"),
    )  # fmt: skip
    metadata = {"corpus": {"path": str(config.corpus), "sha256": data.digest, "images": len(data.items),
                           "shards": len(train_shards), "exclude_split": reader.manifest.exclude_split,
                           "seed": reader.manifest.seed}}  # fmt: skip
    trainer = ClipPretrainer(settings, image_size, batches, config.out, config.device, metadata, progress)
    if config.resume:
        trainer.resume()  # first: a refused resume leaves the run's clip-config.json as it was
    config.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(config.out / CONFIG_FILE, config.model_dump_json(indent=2) + "\n")
    result = trainer.run(dtype=torch.float16 if config.half else torch.float32)
    return {"run": str(config.out), "corpus": str(config.corpus), "images": len(data.items),
            "iterations": result.iterations, "train_seconds": round(result.elapsed_s, 1),
            "last_loss": result.last_loss, "model": str(result.model_path)}  # fmt: skip

