"""``progport clip pretrain`` and ``clip eval`` on a real (tiny) corpus, through the real CLI."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from progport.pipeline.clip.corpus_format import CorpusItem, CorpusReader
from progport.pipeline.clip.pretrain import (
    ClipPretrainRunConfig,
    CorpusBatches,
    RegionLabel,
    also_true,
    categories,
    check_corpus,
    load_corpus,
    names_colour,
)


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", "clip", *args],
        capture_output=True, text=True, timeout=900, check=False, cwd=cwd,
    )  # fmt: skip


@pytest.fixture(scope="module")
def corpus(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("clip")
    done = cli("corpus", "--out", "corpus", "--n", "48", "--size", "64", "--shard-size", "16", "--json", cwd=root)
    assert done.returncode == 0, done.stderr
    return root / "corpus"


TINY = ("--model", "vit-tiny", "--batch", "4", "--threads", "1")


@pytest.mark.slow
def test_pretrain_writes_a_clip_file_that_resumes_and_evaluates(corpus: Path, tmp_path: Path) -> None:
    first = cli("pretrain", "--corpus", str(corpus), "--out", "run", "--iters", "2", *TINY, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    summary = json.loads(first.stdout.splitlines()[-1])
    assert summary["iterations"] == 2 and summary["images"] == 32  # one of three shards held out
    again = cli("pretrain", "--corpus", str(corpus), "--out", "run", "--iters", "2", *TINY, cwd=tmp_path)
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "--resume" in again.stderr
    more = cli("pretrain", "--corpus", str(corpus), "--out", "run", "--iters", "3", "--resume", *TINY, cwd=tmp_path)
    assert more.returncode == 0, more.stderr
    assert json.loads(more.stdout.splitlines()[-1])["iterations"] == 3
    scored = cli("eval", "run", "--corpus", str(corpus), "--threads", "1", cwd=tmp_path)
    assert scored.returncode == 0, scored.stderr
    result = json.loads(scored.stdout.splitlines()[-1])["corpus"]
    assert result["images"] == 16
    pointing = result["seen"]["pointing"]
    assert pointing["n"] > 0 and 0.0 <= pointing["mean"] <= 100.0


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--model", "vit-huge"), "unknown CLIP pretraining preset 'vit-huge'"),
        (("--holdout", "3"), "3 finished shard(s), and --holdout keeps 3"),
        (("--batch", "1000"), "--batch 1000 is more than the corpus"),
        (("--lr", "nan"), "learning_rate"),
    ],
)
def test_bad_pretrain_settings_are_one_line_before_any_work(
    corpus: Path, tmp_path: Path, args: tuple[str, ...], message: str
) -> None:
    done = cli("pretrain", "--corpus", str(corpus), "--out", "run", "--iters", "1", *args, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1 and message in done.stderr
    assert not (tmp_path / "run").exists()


def test_a_missing_corpus_is_one_line(tmp_path: Path) -> None:
    done = cli("pretrain", "--corpus", "nowhere", "--out", "run", "--iters", "1", cwd=tmp_path)
    assert done.returncode == 2 and "not a progport clip corpus" in done.stderr and done.stderr.count("\n") == 1


def test_batches_are_a_function_of_the_iteration_and_mark_captions_also_true(corpus: Path) -> None:
    import open_clip

    config = ClipPretrainRunConfig(corpus=corpus, out=corpus.parent / "unused", settings={"batch_size": 6})
    data = load_corpus(check_corpus(config), range(2))
    tokenizer = open_clip.SimpleTokenizer(context_length=32)
    batches = CorpusBatches(data, seed=3, batch_size=6, tokenizer=tokenizer, templates=("a photo of a {}.",))
    one, same, other = batches(5), batches(5), batches(6)
    assert np.array_equal(one.images.numpy(), same.images.numpy())
    assert np.array_equal(one.region_captions.numpy(), same.region_captions.numpy())
    assert not np.array_equal(one.images.numpy(), other.images.numpy())
    regions = one.regions
    assert bool(regions.allowed[np.arange(len(regions.caption)), regions.caption].all())  # targets stay in
    assert int(regions.image.max()) < 6 and int(regions.object_id.min()) == 0  # backgrounds are regions


def test_which_captions_are_also_true_of_a_region() -> None:
    assert names_colour("a light violet letter Q", "light violet") == "light violet"
    assert names_colour("letter Q", "light violet") is None
    assert also_true(RegionLabel("letter Q shape", None), "letter Q shape", "red")
    assert also_true(RegionLabel("letter Q shape", "red"), "letter Q shape", "red")
    assert not also_true(RegionLabel("letter Q shape", "blue"), "letter Q shape", "red")
    assert not also_true(RegionLabel("bowl", None), "letter Q shape", "red")
    assert also_true(RegionLabel("shape", None), "letter Q shape", "red")  # a category word
    assert also_true(RegionLabel("letter", None), "letter Q shape", "red")
    assert not also_true(RegionLabel("letter", None), "hexagon", "red")
    assert also_true(RegionLabel("shape", None), "hexagon", "red")
    assert not also_true(RegionLabel("shape", None), "red and black flashlight", None)
    assert also_true(RegionLabel("object", None), "red and black flashlight", None)
    assert categories("background") == ()


def test_corpus_reader_counts_match_what_pretrain_reads(corpus: Path) -> None:
    reader = CorpusReader(corpus)
    assert reader.shard_count == 3 and len(reader) == 48


def test_load_corpus_holds_the_images_once(tmp_path: Path, hand_corpus: Callable[..., list[list[CorpusItem]]]) -> None:
    # Issue 31: the items kept every shard's arrays alive beside the stacked copy (twice the images: about
    # 1 GB more for 60,000 images of 64 x 64). Now the items' arrays are rows of the one pair of arrays.
    written = hand_corpus(tmp_path, shards=40, per_shard=2, side=64)  # small shards: little read at once
    reader = CorpusReader(tmp_path)
    tracemalloc.start()
    try:
        data = load_corpus(reader, range(36))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    held = data.images.nbytes + data.masks.nbytes  # 72 images: 1,179,648 bytes (before: a peak of 2.1 times)
    assert peak < 1.5 * held, f"peak {peak} bytes for {held} bytes of images and masks"
    expected = [item for items in written[:36] for item in items]
    assert np.array_equal(data.images, np.stack([item.image for item in expected]))
    assert np.array_equal(data.masks, np.stack([item.mask for item in expected]))
    assert [(i.caption, i.objects) for i in data.items] == [(i.caption, i.objects) for i in expected]
    for row, item in enumerate(data.items):
        assert np.shares_memory(item.image, data.images) and np.array_equal(item.image, data.images[row])
        assert np.shares_memory(item.mask, data.masks) and np.array_equal(item.mask, data.masks[row])
