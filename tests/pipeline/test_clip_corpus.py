"""The CLIP pretraining corpus: its format on disk (checksums, versions) and ``progport clip corpus``."""

from __future__ import annotations

import json
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cli_checks import refused

from progport.cli import main
from progport.core import limits
from progport.errors import DataError
from progport.pipeline.clip.captions import TEMPLATES
from progport.pipeline.clip.compose import MIN_PIXELS, Scene, compose
from progport.pipeline.clip.concepts import inventory, mentions, unseen_concepts, unseen_in_benchmark
from progport.pipeline.clip.corpus import CorpusConfig, CorpusSummary, generate_corpus
from progport.pipeline.clip.corpus_format import (
    MANIFEST,
    CorpusItem,
    CorpusReader,
    read_manifest,
    shard_paths,
    write_shard,
)
from progport.pipeline.clip.sprites import atlas_file, load_atlas

ItemsMaker = Callable[..., list[CorpusItem]]  # the fixtures of tests/pipeline/conftest.py
CorpusMaker = Callable[..., list[list[CorpusItem]]]


def test_format_round_trip(tmp_path: Path, hand_corpus: CorpusMaker) -> None:
    written = hand_corpus(tmp_path)
    reader = CorpusReader(tmp_path)
    assert len(reader) == 6 and reader.shard_count == 2 and reader.complete
    for index, items in enumerate(written):
        read = reader.read_shard(index)
        for mine, theirs in zip(items, read, strict=True):
            assert np.array_equal(mine.image, theirs.image) and np.array_equal(mine.mask, theirs.mask)
            assert (mine.caption, mine.objects) == (theirs.caption, theirs.objects)
    assert reader.concepts() == ("block", "red")


def test_same_items_same_bytes(tmp_path: Path, corpus_items: ItemsMaker) -> None:
    first = write_shard(tmp_path / "a", 0, corpus_items(2))
    second = write_shard(tmp_path / "b", 0, corpus_items(2))
    assert first == second
    for a, b in zip(shard_paths(tmp_path / "a", 0), shard_paths(tmp_path / "b", 0), strict=True):
        assert a.read_bytes() == b.read_bytes()


def test_tampered_shard_is_refused(tmp_path: Path, hand_corpus: CorpusMaker) -> None:
    hand_corpus(tmp_path)
    jsonl = shard_paths(tmp_path, 1)[1]
    jsonl.write_text(jsonl.read_text().replace("red cube", "blue cube"))
    reader = CorpusReader(tmp_path)
    reader.read_shard(0)
    with pytest.raises(DataError, match="does not match its checksum"):
        reader.read_shard(1)


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda m: m.update(version=2), "version 2"),
        (lambda m: m.update(format="other"), "not a progport clip corpus"),
        (lambda m: m.update(extra=1), "invalid manifest at extra"),
        (lambda m: m.update(n="many"), "invalid manifest at n"),
    ],
)
def test_bad_manifest_is_refused(tmp_path: Path, edit: object, needle: str, hand_corpus: CorpusMaker) -> None:
    hand_corpus(tmp_path)
    manifest = json.loads((tmp_path / MANIFEST).read_text())
    edit(manifest)  # type: ignore[operator]
    (tmp_path / MANIFEST).write_text(json.dumps(manifest))
    with pytest.raises(DataError, match=needle):
        CorpusReader(tmp_path)


def test_missing_manifest_or_shard_is_refused(tmp_path: Path, hand_corpus: CorpusMaker) -> None:
    with pytest.raises(DataError, match=r"no manifest\.json"):
        CorpusReader(tmp_path)
    hand_corpus(tmp_path)
    shard_paths(tmp_path, 0)[0].unlink()
    with pytest.raises(DataError, match=r"00000\.npz is missing"):
        CorpusReader(tmp_path)


# --- the generator and `progport clip corpus` ---------------------------------------------------------


def _corpus(folder: Path, **settings: object) -> CorpusSummary:
    """A small corpus (16 images of 64 x 64 in shards of 6 unless ``settings`` say otherwise)."""
    chosen = {"out": folder, "n": 16, "size": 64, "shard_size": 6, "seed": 3, **settings}
    return generate_corpus(CorpusConfig.build(**chosen))


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((folder / "shards").iterdir())}


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One small corpus shared by the read-only tests."""
    folder = tmp_path_factory.mktemp("corpus")
    _corpus(folder)
    return folder


def test_same_bytes_with_one_or_two_workers(small: Path, tmp_path: Path) -> None:
    summary = _corpus(tmp_path, workers=2)
    assert (summary.images, summary.shards, summary.generated) == (16, 3, 16)
    assert _files(tmp_path) == _files(small) and len(_files(small)) == 6
    assert read_manifest(tmp_path) == read_manifest(small)


def test_other_seed_other_bytes(small: Path, tmp_path: Path) -> None:
    _corpus(tmp_path, seed=4)
    assert _files(tmp_path)["00000.npz"] != _files(small)["00000.npz"]


def test_resume_after_deleting_a_shard_gives_the_same_bytes(small: Path, tmp_path: Path) -> None:
    copy = tmp_path / "corpus"
    shutil.copytree(small, copy)
    for file in shard_paths(copy, 1):
        file.unlink()
    npz = shard_paths(copy, 2)[0]
    npz.write_bytes(npz.read_bytes()[:-10])  # a damaged shard is regenerated too
    summary = _corpus(copy)
    assert (summary.kept_shards, summary.generated, summary.images) == (1, 10, 16)
    assert _files(copy) == _files(small)
    assert (copy / MANIFEST).read_bytes() == (small / MANIFEST).read_bytes()


def test_tampered_corpus_shard_is_refused(small: Path, tmp_path: Path) -> None:
    copy = tmp_path / "corpus"
    shutil.copytree(small, copy)
    npz = shard_paths(copy, 0)[0]
    data = bytearray(npz.read_bytes())
    data[len(data) // 2] ^= 1
    npz.write_bytes(bytes(data))
    reader = CorpusReader(copy)
    reader.read_shard(1)
    with pytest.raises(DataError, match="does not match its checksum"):
        reader.read_shard(0)


def test_masks_match_the_objects(small: Path) -> None:
    reader = CorpusReader(small)
    assert len(reader) == 16 and reader.shard_count == 3 and reader.complete
    items = [item for i in range(reader.shard_count) for item in reader.read_shard(i)]
    assert len(items) == 16
    for item in items:
        assert item.image.shape == (64, 64, 3) and item.image.dtype == np.uint8
        assert item.mask.shape == (64, 64) and item.mask.dtype == np.uint8
        assert 1 <= len(item.objects) <= 5
        counts = np.bincount(item.mask.ravel(), minlength=len(item.objects) + 1)
        assert len(counts) == len(item.objects) + 1  # no label without its object
        assert [int(c) for c in counts[1:]] == [o.pixels for o in item.objects]
        for k, o in enumerate(item.objects):  # an object with its parts' pixels (a stand: its two sides)
            assert o.pixels + sum(p.pixels for p in item.objects if p.part_of == k) >= MIN_PIXELS
    assert (small / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _many_items(exclude_split: str | None, count: int, seed: int = 0) -> list[CorpusItem]:
    """``count`` images drawn in this process (no files) from the corpus's own scene."""
    chosen = inventory(exclude_split)  # type: ignore[arg-type]
    scene = Scene(load_atlas(atlas_file(chosen.kinds)), chosen, 64)
    by_kind = scene.kind_sprites()
    rng = np.random.default_rng(seed)
    return [compose(scene, by_kind, rng) for _ in range(count)]


def test_captions_name_their_objects() -> None:
    chosen = inventory()
    items = _many_items(None, 300)
    kinds_seen, templates_seen = set(), set()
    for item in items:
        assert item.caption.endswith(".") and "  " not in item.caption and "{" not in item.caption
        for region in item.objects:
            if region.part_of is not None:  # a corner or side: tests/pipeline/test_clip_parts.py
                continue
            kind = chosen.kind(region.kind)
            kinds_seen.add(kind.family)
            assert any(variant in region.caption for variant in kind.variants), region
            assert (region.colour is None) == (not kind.colourable)
            if region.colour is not None:
                assert region.colour in chosen.colours
            assert " a a" not in f" {region.caption}" and not region.caption.startswith("a orange")
        templates_seen.add(item.caption.split(" ")[0])
    assert kinds_seen == {"shape", "letter", "digit", "primitive", "hole", "object"}
    assert len(TEMPLATES) >= 15
    share = np.mean([r.colour in chosen.benchmark_colours for i in items for r in i.objects if r.colour])
    assert 0.3 < share < 0.5  # the benchmark's colour names are oversampled (40%)


def test_the_evaluations_unseen_group_follows_the_control_corpus_rule() -> None:
    """clip eval's seen/unseen groups of corpus regions: multi-word kinds count too (a test letter, a
    test object, the hole of a test shape were all scored as seen when only whole words were matched)."""
    assert unseen_in_benchmark("letter E shape", None) and unseen_in_benchmark("hammer", None)
    assert unseen_in_benchmark("ring hole", "red") and unseen_in_benchmark("star", "pinkish red")
    assert not unseen_in_benchmark("letter R shape", "red") and not unseen_in_benchmark("block", "electric blue")
    control = inventory("test")
    assert not [k.name for k in control.kinds if unseen_in_benchmark(k.name, None)]
    assert not [c for c in control.colours if unseen_in_benchmark("block", c)]


def test_exclude_split_test_leaves_out_every_unseen_concept(tmp_path: Path) -> None:
    colours, shapes, objects = unseen_concepts()
    chosen = inventory("test")
    assert set(chosen.excluded_words) == {*colours, *shapes, *objects}
    assert not {k.name for k in chosen.kinds} & {*shapes, *objects}
    assert not [c for c in chosen.colours if any(mentions(c, w) for w in colours)]
    assert "pinkish" not in chosen.colours and "dark purple" not in chosen.colours and "blue" in chosen.colours
    letters = {s.split()[1] for s in shapes if s.startswith("letter ")}
    assert letters == {"E", "L", "M"}
    items = _many_items("test", 400)
    summary = _corpus(tmp_path, exclude_split="test")
    manifest = read_manifest(tmp_path)
    assert manifest.exclude_split == "test" and set(manifest.excluded_words) == set(chosen.excluded_words)
    reader = CorpusReader(tmp_path)
    items += [item for i in range(reader.shard_count) for item in reader.read_shard(i)]
    assert summary.images == 16
    captions = [item.caption for item in items] + [r.caption for item in items for r in item.objects]
    for caption in captions:
        for word in (*colours, "ring", "hexagon", "heart"):
            assert not mentions(caption, word), (caption, word)
        for name in objects:
            assert name not in caption.lower(), (caption, name)
        assert not letters & set(re.findall(r"\b[A-Z]\b", caption)), caption  # "letter E", "an E"
    assert not set(reader.concepts()) & set(chosen.excluded_words)


def test_cli_writes_a_corpus_and_resumes_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = ["clip", "corpus", "--out", str(tmp_path), "--n", "8", "--size", "64", "--seed", "1", "--json"]
    with pytest.raises(SystemExit) as ended:
        main(args)
    assert ended.value.code == 0
    first = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (first["images"], first["generated"], first["shards"]) == (8, 8, 1) and first["images_per_second"] > 0
    with pytest.raises(SystemExit):
        main(args)
    second = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert (second["images"], second["generated"], second["kept_shards"]) == (8, 0, 1)


@pytest.mark.parametrize(
    ("extra", "needles"),
    [
        (["--size", "32"], ("--size must be in 64..224, got 32",)),
        (["--size", "500"], ("--size must be in 64..224",)),
        (["--n", "0"], ("--n must be in 1..",)),
        (["--n", "100000000"], ("--n must be in 1..",)),
        (["--seed", "-1"], ("--seed must be in 0..",)),
        (["--workers", "0"], ("--workers must be in 1..256",)),
        (["--shard-size", "0"], ("--shard-size must be in 1..",)),
        (["--exclude-split", "val"], ("--exclude-split must be 'test'", "'val'")),
        (["--n", "many"], ("Invalid value for '--n'",)),
    ],
)
def test_cli_refuses_bad_settings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], needles: tuple[str, ...]
) -> None:
    refused(capsys, ["clip", "corpus", "--out", str(tmp_path / "c"), *extra], *needles)
    assert not (tmp_path / "c").exists()  # refused before any work


def test_cli_refuses_other_settings_in_an_existing_corpus(small: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    copy = tmp_path / "corpus"
    shutil.copytree(small, copy)
    before = _files(copy)
    args = ["clip", "corpus", "--out", str(copy), "--n", "16", "--size", "64", "--shard-size", "6"]
    refused(capsys, [*args, "--seed", "4"], "other settings", "seed differ")
    refused(capsys, [*args, "--seed", "3", "--exclude-split", "test"], "other settings")
    assert _files(copy) == before


def test_cli_refuses_a_folder_of_other_files_and_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    refused(capsys, ["clip", "corpus", "--out", str(tmp_path), "--n", "4"], "holds other files", "notes.txt")
    refused(capsys, ["clip", "corpus", "--out", str(tmp_path / "notes.txt")], "not a folder")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_cli_refuses_a_corpus_too_large_for_the_disk(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    free = shutil.disk_usage(tmp_path).free
    n = min(limits.MAX_CORPUS_IMAGES, free // (224 * 224 * 4) + 10)
    if n >= limits.MAX_CORPUS_IMAGES:
        pytest.skip("this disk holds the largest corpus")
    refused(capsys, ["clip", "corpus", "--out", str(tmp_path / "c"), "--n", str(n), "--size", "224"], "GiB free")


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_after_a_shard_and_the_rerun_finishes_the_same_bytes(tmp_path: Path, signum: int) -> None:
    out = tmp_path / "stopped"
    args = ["clip", "corpus", "--out", str(out), "--n", "400", "--size", "64", "--shard-size", "20", "--json"]
    run = subprocess.Popen([sys.executable, "-m", "progport.cli", *args], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300  # the start (imports, the sprite atlas) is slow on a busy machine
    while time.monotonic() < deadline and run.poll() is None:
        if (out / MANIFEST).exists() and read_manifest(out).shards:
            break
        time.sleep(0.01)
    assert run.poll() is None and (out / MANIFEST).exists() and read_manifest(out).shards, "no shard before the signal"
    run.send_signal(signum)
    _, err = run.communicate(timeout=60)
    assert run.returncode == 128 + signum, err
    assert "Traceback" not in err
    reader = CorpusReader(out)
    assert 0 < reader.shard_count < 20 and not reader.complete
    for index in range(reader.shard_count):
        reader.read_shard(index)  # every listed shard is whole
    generate_corpus(CorpusConfig.build(out=out, n=400, size=64, shard_size=20))
    whole = tmp_path / "whole"
    generate_corpus(CorpusConfig.build(out=whole, n=400, size=64, shard_size=20))
    assert _files(out) == _files(whole)
    assert (out / MANIFEST).read_bytes() == (whole / MANIFEST).read_bytes()
