"""``demos`` against bad state: malformed progress.json, two runs on one folder, too many seeds, missing GIFs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import pytest

from progport.errors import ConfigError, DataError
from progport.tasks.dataset import load_episode
from progport.tasks.demos import LOCK, DemoConfig, Progress, folder_lock, generate, seed_capacity

TASK = "packing-shapes"  # one step per episode: the cheapest oracle


def _config(tmp_path: Path, **changes: object) -> DemoConfig:
    fields: dict[str, object] = {"task": TASK, "split": "train", "n": 1, "out": tmp_path / "data"}
    fields.update(changes)
    fields.setdefault("cache_dir", str(tmp_path / "cache"))
    return DemoConfig(**fields)  # type: ignore[arg-type]


GOOD = {"task": TASK, "split": "train", "format_version": 2}


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[]", "not a JSON object"),
        ('{"task": ', "unreadable progress file"),
        (b"\xff\xfe{}", "unreadable progress file"),
        ("[" * 100_000, "progress file: JSON nested more than 64 levels deep"),  # refused before parsing
        (json.dumps({**GOOD, "attempts": [0, 2]}), "'attempts' is not an object"),
        (json.dumps({**GOOD, "attempts": {"x": 1.0}}), "attempt 'x'"),
        (json.dumps({**GOOD, "attempts": {"0": None}}), "attempt '0': None"),
        (json.dumps({**GOOD, "attempts": {"0": "NaN"}}), "is not a number"),
        (json.dumps({**GOOD, "attempts": {"3": 1.0}}), "seed 3 is not a train seed"),
        (json.dumps({**GOOD, "attempts": {"-2": 1.0}}), "attempt '-2'"),
        (json.dumps({**GOOD, "task": "other"}), "belongs to"),
        (json.dumps({**GOOD, "format_version": 99}), "belongs to"),
    ],
)
def test_malformed_progress_file_is_one_clear_line(tmp_path: Path, text: str | bytes, message: str) -> None:
    config = _config(tmp_path)
    config.folder.mkdir(parents=True)
    path = config.folder / "progress.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    for load in (lambda: Progress(config), lambda: generate(config)):  # generate fails before any attempt
        with pytest.raises(DataError, match=message) as err:
            load()
        assert str(path) in str(err.value) and "\n" not in str(err.value)
    assert sorted(p.name for p in config.folder.iterdir()) == sorted([LOCK, "progress.json"])


def test_version_1_progress_files_resume(tmp_path: Path) -> None:
    config = _config(tmp_path)
    config.folder.mkdir(parents=True)
    (config.folder / "progress.json").write_text(
        json.dumps({**GOOD, "format_version": 1, "attempts": {"0": 0.5}})
    )
    assert Progress(config).rewards == {0: 0.5}


def test_val_progress_of_the_old_split_rule_is_not_resumed(tmp_path: Path) -> None:
    """A val folder begun when val drew the train words (format 2) would mix two vocabularies (issue 28)."""
    config = _config(tmp_path, split="val")
    config.folder.mkdir(parents=True)
    path = config.folder / "progress.json"
    path.write_text(json.dumps({**GOOD, "split": "val", "attempts": {"1": 0.5}}))
    with pytest.raises(DataError, match="made when the val split drew the train words") as err:
        Progress(config)
    assert "\n" not in str(err.value) and "another --out" in str(err.value)
    path.write_text(json.dumps({**GOOD, "split": "val", "format_version": 3, "attempts": {"1": 0.5}}))
    assert Progress(config).rewards == {1: 0.5}
    Progress(config).save()
    assert json.loads(path.read_text())["format_version"] == 3
    train = _config(tmp_path)  # train keeps writing version 2: its files did not change
    train.folder.mkdir(parents=True)
    Progress(train).save()
    assert json.loads((train.folder / "progress.json").read_text())["format_version"] == 2


def _hold_lock(folder: Path) -> subprocess.Popen[str]:
    """Another process holding the folder's lock (as a running ``progport demos`` does) until stdin closes."""
    code = (
        "import fcntl, os, sys; fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT); "
        "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); sys.stdin.read()"
    )
    holder = subprocess.Popen(
        [sys.executable, "-c", code, str(folder / LOCK)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout is not None and holder.stdout.readline() == "locked\n"
    return holder


def test_a_second_run_on_a_locked_folder_fails_at_once(tmp_path: Path) -> None:
    config = _config(tmp_path)
    config.folder.mkdir(parents=True)
    (config.folder / ".episode-000000.npz.abc.tmp").write_bytes(b"another run is writing this")
    holder = _hold_lock(config.folder)
    try:
        started = time.perf_counter()
        with pytest.raises(ConfigError, match="is in use by another `progport demos` run") as err:
            generate(config)
        assert time.perf_counter() - started < 1.0
        assert str(config.folder) in str(err.value) and "\n" not in str(err.value)
        with pytest.raises(ConfigError, match="in use"), folder_lock(config.folder):
            pass
    finally:
        holder.communicate("", timeout=30)
    assert (config.folder / ".episode-000000.npz.abc.tmp").exists()  # the other run's file survived
    with folder_lock(config.folder):  # re-entrant: a caller may hold it around generate
        assert generate(config).episodes == 1
    assert not (config.folder / ".episode-000000.npz.abc.tmp").exists()  # stale now: cleared
    _hold_lock(config.folder).communicate("", timeout=30)  # and it was released


def test_n_beyond_the_splits_seeds_fails_up_front(tmp_path: Path) -> None:
    assert seed_capacity("val") == seed_capacity("test") == 5000
    assert seed_capacity("train") is None and seed_capacity("heldout") is None
    _config(tmp_path, split="val", n=5000)
    with pytest.raises(ConfigError, match="--n 6000 is more than the val split has seeds for: 5000"):
        _config(tmp_path, split="val", n=6000)
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "progport.cli",
            "demos",
            TASK,
            "--split",
            "val",
            "--n",
            "6000",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PROGPORT_CACHE": str(tmp_path / "cache")},
        check=False,
    )
    assert proc.returncode == 2 and proc.stderr.startswith("error: --n 6000 is more than the val split")
    assert proc.stderr.count("\n") == 1 and not (tmp_path / f"{TASK}-val").exists()


@pytest.mark.parametrize("workers", [1, 2])
def test_running_out_of_val_seeds_is_a_clear_error(tmp_path: Path, workers: int) -> None:
    """All but the last val seed already failed: one attempt is left, two successes are asked for."""
    config = _config(tmp_path, split="val", n=2, workers=workers)
    config.folder.mkdir(parents=True)
    attempts = {str(seed): 0.0 for seed in range(1, 9999, 2)}
    progress = {**GOOD, "split": "val", "format_version": 3, "attempts": attempts}
    (config.folder / "progress.json").write_text(json.dumps(progress))
    with pytest.raises(
        ConfigError, match=r"the val split ran out of seeds: .* from all 5000 attempts, 2 asked"
    ):
        generate(config)
    assert "9999" in json.loads((config.folder / "progress.json").read_text())["attempts"]


def test_rerun_with_gif_writes_the_missing_gifs(tmp_path: Path) -> None:
    first = generate(_config(tmp_path, n=2))
    config = _config(tmp_path, n=2, gif=True)
    gifs = sorted(config.folder.glob("episode-*.gif"))
    assert gifs == []
    again = generate(config)
    assert (again.episodes, again.attempts) == (first.episodes, first.attempts)
    assert again.seconds_per_episode == 0.0  # nothing was simulated again
    episodes = sorted(config.folder.glob("episode-*.npz"))
    gifs = sorted(config.folder.glob("episode-*.gif"))
    assert [g.stem for g in gifs] == [e.stem for e in episodes] and len(gifs) == 2
    for gif, episode in zip(gifs, episodes, strict=True):
        assert iio.imread(gif, index=None).shape[0] == load_episode(episode).steps + 1
    stamp = [g.stat().st_mtime_ns for g in gifs]
    generate(config)  # all there: nothing rewritten
    assert [g.stat().st_mtime_ns for g in gifs] == stamp
