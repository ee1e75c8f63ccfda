"""Part regions of the clip corpus (issue 31, part and comparative words): a square outline's tips and
corners and a two-tone stand's lighter and darker side, labelled in the sprite atlas, carved out of
their object's mask as objects of their own (``part_of``) and captioned; read back, pretrained on and
evaluated as parts; and older corpora without them still read."""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage
from shapely.geometry import Polygon, box

from progport.pipeline.clip import structures
from progport.pipeline.clip.captions import PART_VARIANTS
from progport.pipeline.clip.compose import Scene, compose, luminance
from progport.pipeline.clip.concepts import (
    CORNER,
    DARKER_SIDE,
    LIGHTER_SIDE,
    PARTS,
    TIP,
    Inventory,
    inventory,
    mentions,
    unseen_in_benchmark,
)
from progport.pipeline.clip.corpus_format import (
    CORPUS_FORMAT,
    CORPUS_VERSION,
    MANIFEST,
    CorpusItem,
    CorpusManifest,
    CorpusReader,
    RegionCaption,
    ShardEntry,
    encode_shard,
    shard_checksum,
    shard_paths,
    write_shard,
)
from progport.pipeline.clip.pretrain import ClipPretrainRunConfig, CorpusBatches, check_corpus, load_corpus
from progport.pipeline.clip.sprites import Atlas, atlas_file, load_atlas

ItemsMaker = Callable[..., list[CorpusItem]]  # the fixture corpus_items of tests/pipeline/conftest.py
BIG = (36.0, 44.0)  # pixels across at 96: large enough that every part shows


@pytest.fixture(scope="module")
def atlas() -> Atlas:
    return load_atlas(atlas_file(inventory().kinds))


def _scene(atlas: Atlas, kind: str, chosen: Inventory | None = None, size: int = 96) -> Scene:
    """A scene drawing only ``kind``, large."""
    chosen = chosen or inventory()
    return Scene(atlas, replace(chosen, kinds=(replace(chosen.kind(kind), size=BIG),)), size)


def _with_part(atlas: Atlas, kind: str, part: str) -> dict[str, np.ndarray]:
    """The sprites of ``kind`` that have a part named ``part`` (the open outline's, the two-tone stands')."""
    return {kind: np.array([i for i in atlas.of_kind(kind) if part in atlas.part_names[i]])}


def _drawn(
    atlas: Atlas, kind: str, part: str, count: int, chosen: Inventory | None = None
) -> list[CorpusItem]:
    scene = _scene(atlas, kind, chosen)
    sprites = _with_part(atlas, kind, part)
    return [compose(scene, sprites, np.random.default_rng([5, i])) for i in range(count)]


def _parts_of(item: CorpusItem, k: int) -> list[tuple[int, RegionCaption]]:
    """(mask label, region) of the parts of object ``k`` (its index in ``item.objects``)."""
    return [(j, r) for j, r in enumerate(item.objects, start=1) if r.part_of == k]


def _part_captions(part: str, colour: str | None) -> set[str]:
    return {v.format(c=colour) for v in PART_VARIANTS[part]}


def _frame(side: float, bar: float, sides: int) -> Polygon:
    """The outline as one polygon (as ``square_outline`` drew it before its corners were parts)."""
    h = side / 2
    frame = box(-h, -h, h, h).difference(box(-h + bar, -h + bar, h - bar, h - bar))
    return frame.difference(box(h - bar, -h + bar, h, h - bar)) if sides == 3 else frame


def _one_mesh(side: float, bar: float, sides: int) -> list[structures.Part]:
    return [structures.Part(mesh) for mesh in structures._extruded(_frame(side, bar, sides), 0.002)]


def test_outlines_are_split_into_corner_patches_that_cover_the_same_frame() -> None:
    for side, bar, sides in ((0.15, 0.012, 4), (0.15, 0.03, 4), (0.15, 0.015, 3)):
        parts = structures.square_outline(side, bar, sides)
        named = [p.part for p in parts if p.part]
        assert named == ([TIP, TIP, CORNER, CORNER] if sides == 3 else [CORNER] * 4)
        area = sum(float(p.mesh.area_faces[p.mesh.face_normals[:, 2] > 0.9].sum()) for p in parts)
        assert area == pytest.approx(_frame(side, bar, sides).area, rel=1e-6)  # the same outline, in pieces
        h, reach = side / 2, structures.CORNER_REACH * bar
        for part in parts:
            if part.part:
                low, high = part.mesh.bounds[:, :2]
                assert max(high - low) == pytest.approx(reach)  # reaches two bar widths along its bar(s)
                assert np.allclose(np.abs(np.where(np.abs(low) > np.abs(high), low, high)), h)  # at a corner
    tips = [
        p.mesh.bounds[:, :2].mean(axis=0) for p in structures.square_outline(0.15, 0.015, 3) if p.part == TIP
    ]
    assert len(tips) == 2 and all(x > 0 for x, _ in tips)  # the ends of the open +x side


def test_two_tone_stands_name_their_white_half_lighter() -> None:
    shaded = structures.stand(0.12, 0.36, 0.06, True)
    by_name = {p.part: p.rgba for p in shaded if p.part}
    assert set(by_name) == {LIGHTER_SIDE, DARKER_SIDE}
    assert sum(by_name[LIGHTER_SIDE][:3]) > sum(by_name[DARKER_SIDE][:3])
    assert not [p for p in structures.stand(0.12, 0.36, 0.06, False) if p.part]  # one tone: no sides


def test_the_atlas_labels_each_part_of_outlines_and_two_tone_stands(atlas: Atlas) -> None:
    named = (atlas.part_names != "").any(axis=1)
    assert {atlas.kinds[k] for k in atlas.kind[named]} == {"square", "stand"}
    assert not atlas.parts[~named].any()  # no other sprite has a part
    for index in np.flatnonzero(named):
        names = [str(n) for n in atlas.part_names[index] if n]
        labels = atlas.parts[index]
        assert not (labels.astype(bool) & ~atlas.region[index]).any()  # inside what the caption names
        assert set(np.unique(labels)) == set(range(len(names) + 1))  # every part shows in every view
        if names[0] == LIGHTER_SIDE:
            luma = luminance(atlas.rgb[index])
            assert luma[labels == 1].mean() > luma[labels == 2].mean() + 40
    open_outline = [i for i in atlas.of_kind("square") if TIP in atlas.part_names[i]]
    assert open_outline and all(list(atlas.part_names[i]) == [TIP, TIP, CORNER, CORNER] for i in open_outline)


def test_the_split_outline_renders_the_same_picture_as_one_mesh() -> None:
    from progport.pipeline.clip import sprites
    from progport.tasks.assets.cache import AssetCache
    from progport.tasks.client import Client

    client, cache = Client(), AssetCache()
    try:
        views = []
        for model in (partial(structures.square_outline, 0.15, 0.015, 3), partial(_one_mesh, 0.15, 0.015, 3)):
            loaded = sprites._load(client, model, cache)
            views.append([sprites._render(client, loaded, *view) for view in sprites._views()])
            for body in loaded.bodies:
                client.removeBody(body)
    finally:
        client.close()
    for split, one in zip(*views, strict=True):
        assert np.array_equal(split[0], one[0]) and np.array_equal(split[1], one[1])  # RGB and silhouette
        assert set(np.unique(split[3])) == {0, 1, 2, 3, 4} and not one[3].any()


def test_an_open_outline_shows_two_tips_and_two_corners_carved_out_of_it(atlas: Atlas) -> None:
    items = _drawn(atlas, "square", TIP, 12)
    outlines = 0
    for item in items:
        assert not re.search(r"\b(tip|corner|open|end)\b", item.caption), item.caption  # whole objects only
        for k, whole in enumerate(item.objects):
            if whole.part_of is not None:
                continue
            parts = _parts_of(item, k)
            assert sorted(r.kind for _, r in parts) == [CORNER, CORNER, TIP, TIP], item.objects
            outlines += 1
            rest = item.mask == k + 1
            silhouette = rest | np.isin(item.mask, [j for j, _ in parts])
            assert rest.sum() >= 20  # the bars between the corners stay the outline's
            centres: dict[str, list[np.ndarray]] = {TIP: [], CORNER: []}
            for j, region in parts:
                assert region.caption in _part_captions(region.kind, whole.colour), region
                assert region.colour == whole.colour and region.pixels >= 6
                blob = item.mask == j
                assert ndimage.label(blob, structure=np.ones((3, 3)))[1] == 1  # one blob each
                assert (
                    ndimage.binary_dilation(blob, structure=np.ones((3, 3))) & rest
                ).any()  # on the outline
                centres[region.kind].append(np.array(ndimage.center_of_mass(blob)))
            # the tips are the open side's ends: no outline midway between them; the corners close the back
            for name, closed in ((TIP, False), (CORNER, True)):
                r, c = np.rint(sum(centres[name]) / 2).astype(int)
                assert bool(silhouette[r - 1 : r + 2, c - 1 : c + 2].any()) == closed, (name, item.objects)
    assert outlines >= 10


def test_carving_parts_changes_no_pixel_and_only_splits_the_objects(atlas: Atlas) -> None:
    plain = replace(atlas, part_names=np.full_like(atlas.part_names, ""))
    for kind, part in (("square", TIP), ("square", CORNER), ("stand", LIGHTER_SIDE)):
        sprites = _with_part(atlas, kind, part)
        for i in range(6):
            parted = compose(_scene(atlas, kind), sprites, np.random.default_rng([6, i]))
            whole = compose(_scene(plain, kind), sprites, np.random.default_rng([6, i]))
            assert np.array_equal(parted.image, whole.image)
            assert len(whole.objects) == len([r for r in parted.objects if r.part_of is None])
            own = np.zeros(len(parted.objects) + 1, np.uint8)  # each label's object among the whole ones
            for j, region in enumerate(parted.objects, start=1):
                top = j - 1 if region.part_of is None else region.part_of
                own[j] = 1 + len([r for r in parted.objects[:top] if r.part_of is None])
            assert np.array_equal(own[parted.mask], whole.mask)


def test_a_two_tone_stand_has_a_lighter_and_a_darker_side_in_the_image(atlas: Atlas) -> None:
    items = _drawn(atlas, "stand", LIGHTER_SIDE, 16)
    pairs, coloured = 0, 0
    for item in items:
        luma = luminance(item.image)
        for k, whole in enumerate(item.objects):
            if whole.part_of is not None:
                continue
            sides = {r.kind: (item.mask == j, r) for j, r in _parts_of(item, k)}
            if not sides:  # only under a tint too dark to tell the halves apart
                assert luma[item.mask == k + 1].mean() < 60, whole
                continue
            assert set(sides) == {LIGHTER_SIDE, DARKER_SIDE}
            (light, lighter), (dark, darker) = sides[LIGHTER_SIDE], sides[DARKER_SIDE]
            assert luma[light].mean() > luma[dark].mean() + 5, item.objects
            assert lighter.caption in _part_captions(LIGHTER_SIDE, whole.colour), lighter
            assert darker.caption in _part_captions(DARKER_SIDE, whole.colour), darker
            coloured += (
                f"lighter {whole.colour} side" in lighter.caption
                or f"darker {whole.colour} side" in darker.caption
            )
            pairs += 1
        assert not re.search(
            r"\b(lighter|darker|light|dark) (side|end)\b|\blighter\b|\bdarker\b", item.caption
        )
    assert pairs >= 12 and coloured >= 2  # "the lighter brown side": the stand's colour name


def test_a_near_black_stand_names_no_sides(atlas: Atlas) -> None:
    full = inventory()
    dark = replace(full, colours={"black": (0, 0, 0), "soot": (14, 12, 12)}, benchmark_colours=("black",))
    items = _drawn(atlas, "stand", LIGHTER_SIDE, 8, dark)
    assert items and all(r.part_of is None for item in items for r in item.objects)
    assert sum(len(item.objects) for item in items) >= 8  # the stands are there, whole


def test_parts_round_trip_and_the_same_seed_gives_the_same_bytes(atlas: Atlas, tmp_path: Path) -> None:
    items = _drawn(atlas, "square", TIP, 4) + _drawn(atlas, "stand", LIGHTER_SIDE, 4)
    again = _drawn(atlas, "square", TIP, 4) + _drawn(atlas, "stand", LIGHTER_SIDE, 4)
    assert encode_shard(items) == encode_shard(again)
    write_shard(tmp_path, 0, items)
    lines = [json.loads(line) for line in shard_paths(tmp_path, 0)[1].read_text().splitlines()]
    objects = [o for line in lines for o in line["objects"]]
    assert {o["kind"] for o in objects if "part_of" in o} == set(PARTS)
    assert all(("part_of" in o) == (o["kind"] in PARTS) for o in objects)  # a whole object's line as before
    _manifest(tmp_path, len(items), 96, generator={"version": 3})
    read = CorpusReader(tmp_path).read_shard(0)
    for mine, theirs in zip(items, read, strict=True):
        assert mine.objects == theirs.objects and np.array_equal(mine.mask, theirs.mask)


def test_a_part_must_belong_to_an_earlier_whole_object() -> None:
    mask = np.zeros((8, 8), np.uint8)
    mask[1:4, 1:4], mask[5:7, 5:8] = 1, 2
    image = np.zeros((8, 8, 3), np.uint8)
    for part_of in (1, 5, -1):
        bad = CorpusItem(
            image, mask, "a photo of a square.",
            (RegionCaption("square", "red", "square", 9), RegionCaption("corner", "red", CORNER, 6, part_of)),
        )  # fmt: skip
        with pytest.raises(ValueError, match="not an earlier whole object"):
            encode_shard([bad])


def _manifest(folder: Path, n: int, side: int, generator: dict[str, object]) -> None:
    """The manifest of a one-shard corpus written with ``write_shard``."""
    npz, jsonl = (p.read_bytes() for p in shard_paths(folder, 0))
    manifest = CorpusManifest(
        format=CORPUS_FORMAT, version=CORPUS_VERSION, seed=0, n=n, image_size=side, exclude_split=None,
        shard_size=n, excluded_words=(), colours={"red": (255, 0, 0)}, kinds=("square", "stand"),
        generator=generator, shards=(ShardEntry(index=0, count=n, sha256=shard_checksum(npz, jsonl)),),
    )  # fmt: skip
    (folder / MANIFEST).write_text(manifest.to_json())


def test_the_control_corpus_keeps_the_parts(atlas: Atlas) -> None:
    # the part words are the benchmark's train and test words alike: --exclude-split test keeps them
    control = inventory("test")
    assert {"square", "stand"} <= {k.name for k in control.kinds}
    items = _drawn(atlas, "square", TIP, 8, control) + _drawn(atlas, "stand", LIGHTER_SIDE, 8, control)
    parts = [r for item in items for r in item.objects if r.part_of is not None]
    assert {r.kind for r in parts} == set(PARTS)
    for region in parts:
        assert region.colour in control.colours and not unseen_in_benchmark(region.kind, region.colour)
        for word in control.excluded_words:
            assert not (mentions(region.caption, word) if " " not in word else word in region.caption), region


def _two_shard_corpus(folder: Path, items: list[CorpusItem], generator: dict[str, object]) -> None:
    """``items`` as a corpus of two shards (the second held out)."""
    half = len(items) // 2
    entries = tuple(write_shard(folder, i, chunk) for i, chunk in enumerate((items[:half], items[half:])))
    manifest = CorpusManifest(
        format=CORPUS_FORMAT, version=CORPUS_VERSION, seed=0, n=2 * half, image_size=items[0].image.shape[0],
        exclude_split=None, shard_size=half, excluded_words=(), colours={"red": (255, 0, 0)},
        kinds=("square", "stand"), generator=generator, shards=entries,
    )  # fmt: skip
    (folder / MANIFEST).write_text(manifest.to_json())


def _batches(folder: Path, batch: int) -> CorpusBatches:
    import open_clip

    config = ClipPretrainRunConfig(corpus=folder, out=folder.parent / "run", settings={"batch_size": batch})
    data = load_corpus(check_corpus(config), range(2))
    tokenizer = open_clip.SimpleTokenizer(context_length=32)
    return CorpusBatches(data, seed=1, batch_size=batch, tokenizer=tokenizer, templates=("a photo of a {}.",))


def test_a_corpus_of_the_second_generator_still_reads_and_pretrains(
    tmp_path: Path, corpus_items: ItemsMaker
) -> None:
    items = corpus_items(8, 0, 16)
    _two_shard_corpus(tmp_path, items, {"version": 2, "sprites": {"version": 2}})
    assert b"part_of" not in shard_paths(tmp_path, 0)[1].read_bytes()  # its lines, as version 2 wrote them
    reader = CorpusReader(tmp_path)
    assert len(reader) == 8 and all(
        r.part_of is None for i in range(2) for it in reader.read_shard(i) for r in it.objects
    )
    batch = _batches(tmp_path, 4)(0)
    assert (
        int(batch.regions.object_id.max()) == 1 and len(batch.regions.image) == 8
    )  # a cube and a background


def test_pretraining_shows_parts_or_their_whole_object_and_never_pushes_a_part_off_its_object(
    atlas: Atlas, tmp_path: Path
) -> None:
    items = _drawn(atlas, "square", TIP, 6) + _drawn(atlas, "stand", LIGHTER_SIDE, 6)
    _two_shard_corpus(tmp_path, items, {"version": 3})
    batches = _batches(tmp_path, 6)
    parted = whole = 0
    for iteration in range(6):
        batch = batches(iteration)
        regions = batch.regions
        rows = {
            (int(b), int(o)): r for r, (b, o) in enumerate(zip(regions.image, regions.object_id, strict=True))
        }
        data = batches.data
        chosen = np.random.default_rng([1, iteration]).choice(len(data.items), size=6, replace=False)
        for b, index in enumerate(chosen):
            item = data.items[int(index)]
            labels = set(np.unique(batch.masks[b].numpy()).tolist())
            parts = {j: r.part_of for j, r in enumerate(item.objects, start=1) if r.part_of is not None}
            if not parts:
                continue
            if labels & set(parts):  # shown with its parts
                parted += 1
                for j, of in parts.items():
                    parent = rows.get((b, of + 1))
                    if parent is not None:  # an object's caption is true of its part: not a negative
                        assert not bool(regions.allowed[rows[(b, j)], regions.caption[parent]])
            else:  # every part given back to its object, which covers it
                whole += 1
                assert not [j for j in parts if (b, j) in rows]
    assert parted >= 3 and whole >= 3


def test_clip_eval_scores_kinds_on_whole_objects_and_points_at_parts(atlas: Atlas, tmp_path: Path) -> None:
    from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint
    from progport.pipeline.clip.evaluate import corpus_eval
    from progport.testing.tiny_clip import tiny_architecture, tiny_clip

    items = _drawn(atlas, "square", TIP, 2) + _drawn(atlas, "stand", LIGHTER_SIDE, 2)
    _two_shard_corpus(tmp_path / "corpus", items[1:2] + items[3:4] + items[0:1] + items[2:3], {"version": 3})
    clip = tmp_path / "clip.safetensors"
    save_clip_checkpoint(tiny_clip("vit", seed=0), clip, tiny_architecture("vit"))
    held = items[0:1] + items[2:3]
    result = corpus_eval(clip, tmp_path / "corpus", holdout=1)
    wholes = [r for item in held for r in item.objects if r.part_of is None]
    assert result["kinds"] == len({r.kind for r in wholes}) == 2  # "square", "stand": no part kind
    scored = {name: sum(result[group][name]["n"] for group in ("seen", "unseen")) for name in ("kind", "pointing")}
    assert scored["kind"] == len(wholes)  # seen or unseen colour alike
    assert scored["pointing"] == sum(len(item.objects) for item in held) > len(wholes)


def test_the_manifest_records_what_decides_the_parts() -> None:
    # a resumed run must draw parts as the run it finishes did: the sides' contrast rule is recorded,
    # the corner patches' reach is in the atlas's key (so in the atlas's SHA-256)
    from progport.pipeline.clip import corpus, sprites
    from progport.pipeline.clip.compose import SIDE_CONTRAST

    kinds = inventory().kinds
    assert corpus._generator_settings(atlas_file(kinds))["side_contrast"] == list(SIDE_CONTRAST)
    assert sprites.atlas_key(kinds)["corner_reach"] == structures.CORNER_REACH


def test_lighter_and_darker_alone_name_one_half_of_a_stand_and_not_the_other() -> None:
    # towers-of-hanoi grounds "lighter" and "darker" on their own: each is a caption of its half only
    from progport.pipeline.clip.pretrain import RegionLabel, also_true

    for word, own, other in (("lighter", LIGHTER_SIDE, DARKER_SIDE), ("darker", DARKER_SIDE, LIGHTER_SIDE)):
        assert also_true(RegionLabel(word, None), own, "brown")
        assert not also_true(RegionLabel(word, None), other, "brown")
        assert also_true(RegionLabel("side", None), other, "brown")


def test_clip_eval_pools_dense_features_over_the_objects_own_pixels() -> None:
    # MaskCLIP's features are in CLIP's layout (the image transposed); an object's mask must weigh
    # the features at its own pixels: here the "features" are CLIP's input itself, so the pooled
    # vector of a red object's mask is red, not the table's grey
    import torch.nn.functional as F

    from progport.backends.grounding.maskclip.preprocess import to_clip_input
    from progport.pipeline.clip.evaluate import pooled

    image = np.full((64, 64, 3), 128, dtype=np.uint8)
    image[2:14, 40:60] = (255, 0, 0)  # an object off the diagonal: transposed, it would sit elsewhere
    mask = np.zeros((64, 64), dtype=bool)
    mask[2:14, 40:60] = True
    features = F.normalize(to_clip_input([image], (64, 64), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))[0], dim=0)
    red, grey = F.normalize(features.new_tensor([1.0, 0.0, 0.0]), dim=0), features[:, 32, 32]
    vector = pooled(features, mask)
    assert float(vector @ red) > 0.99 and float(vector @ grey) < 0.7
