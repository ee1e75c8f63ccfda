"""Episode files and demo generation: round trip, corruption detection, resuming, determinism, CLI."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from progport.cli import build_app
from progport.errors import DataError
from progport.tasks.dataset import Dataset, Episode, encode, episode_name, load_episode, save_episode
from progport.tasks.demonstrator_run import run_demonstrator
from progport.tasks.demos import DemoConfig, generate
from progport.tasks.env import TabletopEnv

MakeEnv = Callable[..., TabletopEnv]
TASK = "put-blocks-in-bowls"


@pytest.fixture(scope="module")
def episode(make_env: MakeEnv) -> Episode:
    result = run_demonstrator(make_env(TASK, "test"), 10001, record=True)
    assert result.success and result.episode is not None
    return result.episode


def test_round_trip(episode: Episode, tmp_path: Path) -> None:
    path = tmp_path / "e.npz"
    save_episode(path, episode)
    back = load_episode(path)
    assert (back.task, back.split, back.seed, back.steps) == (TASK, "test", 10001, episode.steps)
    for name in ("rgb", "segm", "pick_target", "place_target", "actions", "rewards"):
        assert np.array_equal(getattr(back, name), getattr(episode, name)), name
    assert np.abs(back.height - episode.height).max() <= 5e-5 + 1e-7  # quantised to 0.1 mm
    assert back.instructions == episode.instructions
    assert back.objects == tuple(dict(o) for o in episode.objects)
    assert back.total_reward == pytest.approx(1.0)
    assert back.observation(0).instruction == episode.instructions[0]
    assert back.action(0) == episode.action(0)
    assert path.stat().st_size < 1_000_000 * episode.steps  # well under 1 MB per step


def test_encoding_is_byte_identical(episode: Episode, make_env: MakeEnv) -> None:
    again = run_demonstrator(make_env(TASK, "test"), 10001, record=True).episode
    assert again is not None
    assert encode(episode) == encode(again)


def _corrupt_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("rgb.npy")
    data[info.header_offset + 200] ^= 0xFF  # inside the compressed rgb member
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda p: p.write_bytes(p.read_bytes()[: len(p.read_bytes()) // 2]), "truncated or corrupt"),
        (_corrupt_byte, "corrupt|checksum"),
        (lambda p: p.write_bytes(b"not a zip file"), "truncated or corrupt"),
        (lambda p: p.unlink(), "does not exist"),
    ],
)
def test_damaged_files_are_reported_with_their_name(
    episode: Episode, tmp_path: Path, damage: Callable[[Path], object], message: str
) -> None:
    path = tmp_path / "episode-010001.npz"
    save_episode(path, episode)
    damage(path)
    with pytest.raises(DataError, match=message) as err:
        load_episode(path)
    assert str(path) in str(err.value)


def test_modified_array_fails_the_checksum(episode: Episode, tmp_path: Path) -> None:
    path = tmp_path / "e.npz"
    save_episode(path, episode)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["rewards"] = arrays["rewards"] * 0.5
    np.savez_compressed(path, **arrays)
    with pytest.raises(DataError, match="checksum mismatch"):
        load_episode(path)


def test_newer_format_is_refused(episode: Episode, tmp_path: Path) -> None:
    path = tmp_path / "e.npz"
    save_episode(path, episode)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(bytes(arrays["meta"]).decode())
    meta["format_version"] = 99
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez_compressed(path, **arrays)
    with pytest.raises(DataError, match="format version 99 is not supported"):
        load_episode(path)


def _format_version(path: Path) -> int:
    with np.load(path) as data:
        return int(json.loads(bytes(data["meta"]).decode())["format_version"])


def test_val_files_record_the_split_rule(episode: Episode, tmp_path: Path) -> None:
    """Val draws the test words now (format 3); a val file of format 2 drew the train words and still
    loads as such; train and test files keep format 2, byte for byte (issue 28)."""
    save_episode(tmp_path / "test.npz", episode)
    assert _format_version(tmp_path / "test.npz") == 2 and episode.vocabulary == "test"
    val = dataclasses.replace(episode, split="val", vocabulary="")
    assert val.vocabulary == "test"
    save_episode(tmp_path / "val.npz", val)
    assert _format_version(tmp_path / "val.npz") == 3
    assert (load_episode(tmp_path / "val.npz").split, load_episode(tmp_path / "val.npz").vocabulary) == (
        "val",
        "test",
    )
    old = dataclasses.replace(episode, split="val", vocabulary="train")  # as the old rule made it
    save_episode(tmp_path / "old.npz", old)
    assert _format_version(tmp_path / "old.npz") == 2
    back = load_episode(tmp_path / "old.npz")
    assert (back.split, back.vocabulary, back.seed) == ("val", "train", episode.seed)
    assert encode(back) == (tmp_path / "old.npz").read_bytes()  # re-encoding keeps what it says


@pytest.mark.slow
def test_generate_is_resumable_and_worker_independent(tmp_path: Path, sim_cache: str) -> None:
    config = DemoConfig(task=TASK, split="val", n=3, out=tmp_path / "a", cache_dir=sim_cache)
    first = generate(config)
    assert (first.episodes, first.task, first.split) == (3, TASK, "val")
    assert first.attempts >= 3 and 0.0 <= first.mean_reward <= 1.0
    folder = config.folder
    files = sorted(folder.glob("episode-*.npz"))
    attempts = json.loads((folder / "progress.json").read_text())["attempts"]
    assert len(attempts) == first.attempts
    assert [f.name for f in files] == [episode_name(int(s)) for s, r in attempts.items() if r > 0.99]
    # Interrupted run: one episode lost, one half-written temp file left behind.
    files[1].unlink()
    (folder / ".episode-000099.npz.tmp").write_bytes(b"partial")
    resumed = generate(config)
    assert (resumed.episodes, resumed.attempts) == (first.episodes, first.attempts)
    assert resumed.mean_reward == pytest.approx(first.mean_reward)
    assert files[1].exists()
    assert not (folder / ".episode-000099.npz.tmp").exists()  # stale temp files are cleared
    # The same episodes come out byte-identical with two workers.
    parallel = DemoConfig(task=TASK, split="val", n=3, out=tmp_path / "b", workers=2, cache_dir=sim_cache)
    generate(parallel)
    names = sorted(p.name for p in parallel.folder.glob("episode-*.npz"))
    assert names == sorted(p.name for p in folder.glob("episode-*.npz"))
    for name in names:
        assert (folder / name).read_bytes() == (parallel.folder / name).read_bytes()
    assert len(Dataset(folder)) == 3
    assert all(e.total_reward > 0.99 for e in Dataset(folder))


@pytest.mark.slow
def test_demos_cli_json_contract(tmp_path: Path, sim_cache: str) -> None:
    env = {**os.environ, "PROGPORT_CACHE": sim_cache}
    cmd = [
        sys.executable,
        "-m",
        "progport.cli",
        "demos",
        TASK,
        "--split",
        "test",
        "--n",
        "2",
        "--out",
        str(tmp_path),
        "--json",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1  # stdout holds only the summary (the progress bar goes to stderr)
    summary = json.loads(lines[-1])
    assert list(summary) == ["task", "split", "episodes", "attempts", "mean_reward", "seconds_per_episode"]
    assert summary["task"] == TASK and summary["split"] == "test" and summary["episodes"] == 2
    assert summary["attempts"] >= 2 and 0.0 <= summary["mean_reward"] <= 1.0
    assert summary["seconds_per_episode"] > 0
    assert len(Dataset(tmp_path / f"{TASK}-test")) == 2


def test_cli_user_errors(tmp_path: Path) -> None:
    runner = CliRunner()
    app = build_app()
    result = runner.invoke(app, ["demos", "no-such-task", "--n", "1", "--out", str(tmp_path)])
    assert isinstance(result.exception, Exception) and "unknown task 'no-such-task'" in str(result.exception)
    result = runner.invoke(
        app, ["demos", "separating-location-piles", "--split", "train", "--n", "1", "--out", str(tmp_path)]
    )
    assert "has no split 'train'" in str(result.exception)


def test_cli_error_exit_code(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "progport.cli", "demos", "packing-boxes", "--n", "1", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: unknown task 'packing-boxes'") and "Traceback" not in proc.stderr


def test_tasks_and_show_commands(tmp_path: Path, sim_cache: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PROGPORT_CACHE", sim_cache)
    runner = CliRunner()
    app = build_app()
    listed = runner.invoke(app, ["tasks", "--json"])
    assert listed.exit_code == 0, listed.output
    rows = [json.loads(line) for line in listed.output.strip().splitlines()]
    row = next(r for r in rows if r["task"] == "separating-location-piles")
    assert row["splits"] == ["test", "val"] and row["max_steps"] == 20 and row["primitive"] == "push"
    out = tmp_path / "scene.png"
    shown = runner.invoke(app, ["show", TASK, "--seed", "10001", "--out", str(out)])
    assert shown.exit_code == 0, shown.output
    from PIL import Image

    with Image.open(out) as image:
        assert image.width == 320 * 3 and image.height > 160 * 3  # transposed, with a caption band
    assert "put the" in shown.output and "(test, seed 10001)" in shown.output


@pytest.mark.slow
def test_ctrl_c_leaves_a_consistent_folder(tmp_path: Path, sim_cache: str) -> None:
    import signal
    import time

    env = {**os.environ, "PROGPORT_CACHE": sim_cache}
    cmd = [
        sys.executable,
        "-m",
        "progport.cli",
        "demos",
        TASK,
        "--n",
        "200",
        "--out",
        str(tmp_path),
        "--workers",
        "2",
    ]
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    progress = tmp_path / f"{TASK}-train" / "progress.json"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (
        progress.exists() and json.loads(progress.read_text())["attempts"]
    ):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    proc.communicate(timeout=60)
    assert proc.returncode == 130
    folder = progress.parent
    assert not list(folder.glob(".*.tmp")), "a half-written file was left behind"
    attempts = json.loads(progress.read_text())["attempts"]
    assert attempts
    for seed, reward in attempts.items():
        if reward > 0.99:
            load_episode(folder / episode_name(int(seed)))
