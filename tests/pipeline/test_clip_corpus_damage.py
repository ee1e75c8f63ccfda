"""A damaged corpus manifest or shard, and a --holdout past the corpus, are one ``error:`` line before
any training or scoring (issue 27, round 3, part B): before, a shard listed twice was trained on and
scored as held out, ``clip eval --holdout 99`` scored every shard (the training ones among them), and
a manifest whose image size differs from its shards' arrays trained without a word."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from progport.errors import DataError
from progport.pipeline.clip.corpus_format import MANIFEST, CorpusItem, CorpusReader

CorpusMaker = Callable[..., list[list[CorpusItem]]]  # the fixture hand_corpus of tests/pipeline/conftest.py


@pytest.fixture
def corpus(tmp_path: Path, hand_corpus: CorpusMaker) -> Path:
    """Three shards of two 8 x 8 items, written with the format API alone."""
    hand_corpus(tmp_path / "corpus", shards=3, per_shard=2)
    return tmp_path / "corpus"


def _edit(folder: Path, change: Callable[[dict[str, Any]], None]) -> None:
    manifest = json.loads((folder / MANIFEST).read_text())
    change(manifest)
    (folder / MANIFEST).write_text(json.dumps(manifest))


@pytest.mark.parametrize(
    ("change", "needle"),
    [
        (lambda m: m["shards"].append(m["shards"][0]), "not each listed once in increasing order"),
        (lambda m: m["shards"].reverse(), "not each listed once in increasing order"),
        (lambda m: m["shards"][1].update(count=-4), "shard 1 of -4 images is not one of 6 images in shards of 2"),
        (lambda m: m["shards"][2].update(index=7), "shard 7 of 2 images is not one of 6"),
        (lambda m: m.update(n=-5), "n is -5, not in 1.."),
        (lambda m: m.update(shard_size=0), "shard_size is 0, not in 1.."),
        (lambda m: m.update(image_size=100000), "image_size is 100000, not in 1..224"),
    ],
)
def test_an_inconsistent_manifest_is_refused_naming_it(
    corpus: Path, change: Callable[[dict[str, Any]], None], needle: str
) -> None:
    _edit(corpus, change)
    with pytest.raises(DataError, match="invalid manifest: ") as caught:
        CorpusReader(corpus)
    assert needle in str(caught.value) and str(corpus / MANIFEST) in str(caught.value)


def test_shards_of_another_size_than_the_manifest_says_are_refused(corpus: Path) -> None:
    _edit(corpus, lambda m: m.update(image_size=16))
    with pytest.raises(DataError, match=r"shard 0 holds uint8 images \(8, 8, 3\).* not the manifest's uint8 images of 16x16"):
        CorpusReader(corpus).read_shard(0)


def test_clip_eval_refuses_a_holdout_past_the_corpus_before_loading_a_model(corpus: Path, tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "progport.cli", "clip", "eval", str(tmp_path / "no-model.safetensors"),
         "--corpus", str(corpus), "--holdout", "4"],
        capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        f"error: --holdout 4 is more than the 3 finished shard(s) of {corpus}; "
        "give the --holdout the run was pretrained with"
    ]


def test_clip_corpus_refuses_a_file_named_shards_before_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from cli_checks import refused

    (tmp_path / "shards").write_text("mine")
    refused(capsys, ["clip", "corpus", "--out", str(tmp_path), "--n", "4", "--size", "64"],
            "shards is a file, not the folder of a corpus's shards")  # fmt: skip
    assert [p.name for p in tmp_path.iterdir()] == ["shards"]
