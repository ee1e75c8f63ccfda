"""Rerunning ``demos`` never deletes episodes already on disk, and leaves no speculative extras."""

from __future__ import annotations

from pathlib import Path

from progport.tasks.demos import DemoConfig, generate


def test_smaller_n_keeps_existing_episodes(tmp_path: Path) -> None:
    cache = str(tmp_path / "cache")
    big = DemoConfig(task="packing-shapes", split="train", n=3, out=tmp_path, cache_dir=cache)
    assert generate(big).episodes == 3
    files = sorted(p.name for p in big.folder.glob("episode-*.npz"))
    small = DemoConfig(task="packing-shapes", split="train", n=2, out=tmp_path, cache_dir=cache)
    summary = generate(small)
    assert summary.episodes == 2
    assert sorted(p.name for p in big.folder.glob("episode-*.npz")) == files


def test_files_of_unrecorded_speculative_attempts_are_removed(tmp_path: Path) -> None:
    """A parallel worker may finish writing an episode after the n-th success was recorded."""
    cache = str(tmp_path / "cache")
    config = DemoConfig(task="packing-shapes", split="train", n=1, out=tmp_path, cache_dir=cache)
    config.folder.mkdir(parents=True)
    older = config.folder / "episode-999001.npz"  # on disk before the run: never deleted
    older.write_bytes(b"kept")
    stray = config.folder / "episode-999003.npz"

    def late_worker(done: int, tried: int) -> None:
        if done >= 1:  # as if an in-flight attempt wrote its file once the target was reached
            stray.write_bytes(b"speculative")

    assert generate(config, on_progress=late_worker).episodes == 1
    assert older.read_bytes() == b"kept"
    assert not stray.exists()
    assert len(list(config.folder.glob("episode-*.npz"))) == 2
