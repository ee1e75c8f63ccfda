"""A refused run leaves no new ``--out`` behind (issue 27, round 3, item A2): ``train``, ``grounding
train`` and ``clip pretrain`` take their folder's lock, then find a damaged input; before, the folder
stayed holding only ``.progport.lock``. Through the real CLI."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py
pytestmark = pytest.mark.slow  # about 6 s a command (the imports of torch, open_clip, pybullet)
TRAIN = ["--tasks", "packing-shapes", "--demos", "2", "--batch", "2", "--iters", "2"]


@pytest.fixture(scope="module")
def damaged(progport: Runner, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    """Two demonstrations with one episode file cut short, a corpus with a damaged shard, the cache."""
    root = tmp_path_factory.mktemp("damaged")
    cache, demos, corpus = root / "cache", root / "demos", root / "corpus"
    done = progport("demos", "packing-shapes", "--n", "2", "--out", str(demos), cache=cache)
    assert done.returncode == 0, done.stderr
    episode = sorted((demos / "packing-shapes-train").glob("episode-*.npz"))[-1]
    episode.write_bytes(episode.read_bytes()[:100])
    args = ["clip", "corpus", "--out", str(corpus), "--n", "16", "--size", "64", "--shard-size", "8"]
    done = progport(*args, cache=cache)
    assert done.returncode == 0, done.stderr
    shard = corpus / "shards" / "00000.npz"
    shard.write_bytes(shard.read_bytes()[:-10] + b"0123456789")
    return demos, corpus, cache


@pytest.mark.parametrize("command", ["train", "grounding train", "clip pretrain"])
def test_a_run_refused_after_its_lock_leaves_no_folder(
    progport: Runner, damaged: tuple[Path, Path, Path], tmp_path: Path, command: str
) -> None:
    demos, corpus, cache = damaged
    out = tmp_path / "new" / "run"
    args = {
        "train": ["train", *TRAIN, "--grounding", "gt", "--data", str(demos)],
        "grounding train": ["grounding", "train", *TRAIN, "--data", str(demos)],
        "clip pretrain": ["clip", "pretrain", "--corpus", str(corpus), "--model", "vit-tiny", "--iters", "2",
                          "--batch", "4"],
    }[command]  # fmt: skip
    done = progport(*args, "--out", str(out), cache=cache)
    assert done.returncode == 2, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "damaged" in errors[0] or "corrupt" in errors[0], errors[0]
    assert not (tmp_path / "new").exists()  # nor the parent it made

