"""Rerunning ``demos`` with a smaller --n never deletes episodes that were already on disk."""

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
