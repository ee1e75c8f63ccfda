"""The clip corpus's structural kinds (issue 31, "improve kinds"): rings, ropes, square outlines, peg
stands and boards with a shaped hole, rendered into the sprite atlas, captioned, and (for a hole)
masked by the hole alone; and the versions that keep old corpora apart from new ones."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from functools import partial
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy import ndimage

from progport.errors import ConfigError
from progport.pipeline.clip import structures
from progport.pipeline.clip.compose import MIN_PIXELS, REFERENCE_SIZE, SIZE_RANGE, Scene, _sprite, compose
from progport.pipeline.clip.concepts import Inventory, hole_kind, inventory
from progport.pipeline.clip.corpus import GENERATOR_VERSION, CorpusConfig, generate_corpus
from progport.pipeline.clip.corpus_format import MANIFEST, CorpusItem, CorpusReader, read_manifest
from progport.pipeline.clip.sprites import (
    AZIMUTHS,
    LIGHTS,
    SPRITE_VERSION,
    TILTS,
    Atlas,
    atlas_file,
    atlas_key,
    load_atlas,
    model_builders,
    model_description,
)

STRUCTURES = ("ring", "square", "rope", "stand")
HOLES = ("star hole", "letter R shape hole", "ring hole", "square hole")


@pytest.fixture(scope="module")
def atlas() -> Atlas:
    return load_atlas(atlas_file(inventory().kinds))


def _only(kinds: tuple[str, ...]) -> Inventory:
    """The full inventory drawing only ``kinds``."""
    full = inventory()
    return replace(full, kinds=tuple(full.kind(name) for name in kinds))


def _items(atlas: Atlas, kinds: tuple[str, ...], count: int, seed: int = 0) -> list[CorpusItem]:
    scene = Scene(atlas, _only(kinds), 64)
    by_kind = scene.kind_sprites()
    rng = np.random.default_rng(seed)
    return [compose(scene, by_kind, rng) for _ in range(count)]


def _extent(builder: structures.Builder) -> np.ndarray:
    """The (x, y, z) extents of a model in metres."""
    mesh = trimesh.util.concatenate([part.mesh for part in builder()])
    return np.asarray(mesh.extents)


def test_structure_models_have_natural_sizes() -> None:
    models = structures.structure_models()
    assert set(models) == set(STRUCTURES)
    ranges = {  # (largest side, height) in metres
        "ring": ((0.06, 0.1), (0.005, 0.02)), "square": ((0.149, 0.151), (0.0, 0.003)),
        "rope": ((0.1, 0.3), (0.014, 0.016)), "stand": ((0.29, 0.37), (0.04, 0.08)),
    }  # fmt: skip
    for name, builders in models.items():
        (low, high), (z_low, z_high) = ranges[name]
        for builder in builders:
            x, y, z = _extent(builder)
            assert low <= max(x, y) <= high and z_low <= z <= z_high, (name, x, y, z)
    for board in structures.hole_models("star"):
        x, y, z = _extent(board)
        assert 0.1 <= max(x, y) <= 0.13 and z == pytest.approx(0.01)


def test_ropes_are_fixed_curves_of_different_shapes() -> None:
    curves = [structures.rope_curve(m, 20, 0.014) for m in range(structures.ROPE_MODELS)]
    assert np.array_equal(curves[0], structures.rope_curve(0, 20, 0.014))  # the atlas is the same everywhere
    steps = np.linalg.norm(np.diff(curves[0], axis=0), axis=1)
    assert np.allclose(steps, 0.014)  # beads touch all along
    spans = {round(float(np.ptp(c, axis=0).max()), 3) for c in curves}
    assert len(spans) == len(curves)  # no two alike


def test_every_structure_and_hole_is_in_the_atlas(atlas: Atlas) -> None:
    views = len(LIGHTS) * (1 + (len(TILTS) - 1) * len(AZIMUTHS))  # a straight-down view has no azimuth
    for name in (*STRUCTURES, *HOLES):
        indices = atlas.of_kind(name)
        expected = len([m for kind, m in model_builders((inventory().kind(name),)) if kind == name])
        assert len(indices) == expected * views and expected >= (2 if "hole" in name else 3), name
        pixels = atlas.alpha[indices].sum(axis=(1, 2))
        assert pixels.min() >= 60 and pixels.max() < 64 * 64, name  # seen, and inside the frame
        white = atlas.rgb[indices][atlas.alpha[indices]].mean()
        assert white > 100, name  # colourable kinds are rendered light, to be tinted
    for name in STRUCTURES:  # a structure is named by its whole silhouette
        indices = atlas.of_kind(name)
        assert np.array_equal(atlas.region[indices], atlas.alpha[indices])


def test_a_hole_region_is_the_hole_not_the_board(atlas: Atlas) -> None:
    kinds = [k for k in inventory().kinds if k.family == "hole"]
    assert len(kinds) == 20  # every kit shape, its letters included
    for kind in kinds:
        for index in atlas.of_kind(kind.name):
            alpha, region, rgb = atlas.alpha[index], atlas.region[index], atlas.rgb[index].astype(float)
            board = alpha & ~region
            assert region.sum() >= 40 and board.sum() >= 40, kind.name
            assert not (region & ~alpha).any()  # inside the model's outline...
            assert not ndimage.binary_dilation(region, iterations=1)[~alpha].any()  # ...and surrounded by it
            assert rgb[region].mean() < 0.5 * rgb[board].mean(), kind.name  # not the board's pixels


def test_composed_holes_are_masked_by_the_hole(atlas: Atlas) -> None:
    items = _items(atlas, HOLES, 40)
    seen = 0
    for item in items:
        grey = item.image.astype(float).mean(axis=2)
        for k, region in enumerate(item.objects, start=1):
            assert region.colour is None and region.kind in HOLES
            assert region.caption.endswith("hole") or "hole for a" in region.caption, region.caption
            hole = item.mask == k
            around = ndimage.binary_dilation(hole, iterations=1) & ~hole & (item.mask == 0)
            if hole.sum() >= 30:
                seen += 1
                assert grey[around].mean() > grey[hole].mean() + 20, region  # a board rims the hole
    assert seen >= 10


def test_structures_are_captioned_with_their_variants(atlas: Atlas) -> None:
    items = _items(atlas, (*STRUCTURES, *HOLES), 300, seed=1)
    full = inventory()
    variants: dict[str, set[str]] = {name: set() for name in (*STRUCTURES, *HOLES)}
    for item in items:
        for region in item.objects:
            if region.part_of is not None:  # a corner or side: tests/pipeline/test_clip_parts.py
                continue
            kind = full.kind(region.kind)
            named = [v for v in kind.variants if re.search(rf"\b{re.escape(v)}\b", region.caption)]
            assert named, region
            variants[kind.name].update(named)
            assert (region.colour is None) == (kind.family == "hole")
        assert (
            any(v in item.caption for r in item.objects for v in full.kind(r.kind).variants)
            or not item.objects
        )
    assert variants["ring"] >= {"ring", "disk"} and variants["square"] >= {"square", "zone"}
    assert variants["stand"] == {"stand", "peg stand"} and variants["rope"] == {"rope"}
    assert variants["letter R shape hole"] >= {"letter R shape hole", "letter R hole"}
    assert variants["star hole"] >= {"star hole", "star shaped hole"}


def test_the_control_corpus_keeps_the_seen_structures_only() -> None:
    full, control = inventory(), inventory("test")
    assert len({k.name for k in full.kinds}) == len(full.kinds)  # a kind's name is its concept: one each
    names = {k.name for k in control.kinds}
    assert {"square", "rope", "stand", "star hole", "letter R shape hole", "square hole"} <= names
    # "ring" is a test-only kit shape of the benchmark (its towers-of-hanoi rings are bootstrapped too):
    # the control corpus shows no ring at all, nor a hole of any test-only shape
    assert not names & {"ring", "ring hole", "hexagon hole", "letter E shape hole", "letter M shape hole"}
    assert len([k for k in full.kinds if k.family == "hole"]) == 20
    assert len([k for k in control.kinds if k.family == "hole"]) == 14
    assert hole_kind("letter R shape") == "letter R shape hole"
    holes = sum(k.weight for k in full.kinds if k.family == "hole")
    assert holes == pytest.approx(4.0)  # all holes together are drawn as often as four kinds


def test_new_corpora_record_the_new_versions_and_old_ones_still_load(tmp_path: Path) -> None:
    config = CorpusConfig.build(out=tmp_path / "corpus", n=6, size=64, shard_size=3, seed=0)
    generate_corpus(config)
    manifest = read_manifest(config.out)
    assert manifest.generator["version"] == GENERATOR_VERSION == 3
    assert manifest.generator["sprites"]["version"] == SPRITE_VERSION == 3
    assert {"rope", "stand", "star hole"} <= set(manifest.kinds)
    raw = json.loads((config.out / MANIFEST).read_text())
    for old in (2, 1):  # as a corpus of the second (structures) or first generator says
        raw["generator"]["version"] = old
        raw["generator"]["sprites"]["version"] = old
        (config.out / MANIFEST).write_text(json.dumps(raw))
        reader = CorpusReader(config.out)  # an old corpus is read as before (pretraining reads it so)
        assert len(reader) == 6 and len(reader.read_shard(1)) == 3
        with pytest.raises(ConfigError, match="other settings \\(generator differs\\)"):
            generate_corpus(config)  # but never finished or mixed with new shards


def test_ropes_and_holes_are_drawn_large_enough_to_be_kept(atlas: Atlas) -> None:
    # drawn as small as a block, a rope's beads and a board's hole fell under MIN_PIXELS: a third of
    # the ropes were dropped from the corpus
    full = inventory()
    scene = Scene(atlas, full, 64)
    assert full.kind("block").size is None
    for name in ("rope", "star hole", "letter R shape hole"):
        low = full.kind(name).size or SIZE_RANGE
        width = round(low[0] * 64 / REFERENCE_SIZE)
        kept = [
            (_sprite(scene, int(i), width, 30.0)[2] >= 0.5).sum() >= MIN_PIXELS for i in atlas.of_kind(name)
        ]
        assert np.mean(kept) >= 0.95, (name, width, np.mean(kept))


def test_the_atlas_key_names_every_model_with_its_sizes() -> None:
    # a structure's size or curve changed without a SPRITE_VERSION bump reused the stale cached atlas
    kinds = inventory().kinds
    models = atlas_key(kinds)["models"]
    assert len(models) == len(model_builders(kinds))
    assert "ring: ring(0.034, 0.015, 0.015)" in models and "rope: rope(5,)" in models
    assert "star hole: holed_board('star', 'square')" in models and "hammer: hammer" in models
    assert model_description(partial(structures.ring, 0.034, 0.015, 0.015)) != model_description(
        partial(structures.ring, 0.035, 0.015, 0.015)
    )
