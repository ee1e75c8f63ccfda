"""A full disk or a read-only folder is one ``error:`` line and exit 2, never a traceback (issue 27,
item 6): real ENOSPC and EROFS from small tmpfs mounts (root only; skipped where mount is refused)."""

from __future__ import annotations

import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path
from subprocess import CompletedProcess

import pytest

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


def _mount(path: Path, options: str) -> Iterator[Path]:
    path.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True, check=False)


@pytest.fixture
def full(tmp_path: Path) -> Iterator[Path]:
    """A 16 KiB file system: the first file of any size fills it (ENOSPC)."""
    yield from _mount(tmp_path / "full", "size=16k")


@pytest.fixture
def readonly(tmp_path: Path) -> Iterator[Path]:
    """A read-only file system (EROFS; chmod does not stop root)."""
    yield from _mount(tmp_path / "ro", "ro,size=16k")


@pytest.fixture(scope="module")
def data(progport: Runner, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two packing-shapes demonstrations on an ordinary disk, and the asset cache."""
    root = tmp_path_factory.mktemp("data")
    done = progport("demos", "packing-shapes", "--n", "2", "--out", str(root / "demos"), cache=root / "cache")
    assert done.returncode == 0, done.stderr
    return root / "demos", root / "cache"


def _one_line(done: CompletedProcess[str], start: str) -> None:
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    last = done.stderr.strip().splitlines()[-1]  # (a command may draw its progress bar first)
    assert last.startswith(f"error: {start}"), done.stderr
    assert [line for line in done.stderr.splitlines() if line.startswith("error:")] == [last]


@pytest.mark.slow
def test_a_full_disk_is_one_line(progport: Runner, full: Path, data: tuple[Path, Path]) -> None:
    demos, cache = data
    train = [
        "--tasks",
        "packing-shapes",
        "--demos",
        "2",
        "--batch",
        "2",
        "--iters",
        "2",
        "--data",
        str(demos),
    ]
    cases = {
        f"cannot write {full}/d/packing-shapes-train/": ["demos", "packing-shapes", "--n", "3", "--out", f"{full}/d"],
        f"cannot write {full}/viz/": ["run", "packing-shapes", "--episodes", "1", "--viz", f"{full}/viz"],
        f"cannot write {full}/t/": ["train", *train, "--grounding", "gt", "--out", f"{full}/t"],
        f"cannot write {full}/g/": ["grounding", "train", *train, "--out", f"{full}/g"],
        f"cannot write {full}/x/": ["experiment", "zero-shot", "--methods", "progport", "--settings", "single",
                                    *train[:-2], "--episodes", "1", "--data", str(demos), "--out", f"{full}/x"],
    }  # fmt: skip
    for start, args in cases.items():
        _one_line(progport(*args, cache=cache), start)
        assert not list(full.rglob("*.tmp")), "a temporary was left behind"


@pytest.mark.slow
def test_a_read_only_folder_is_refused_before_work(
    progport: Runner, readonly: Path, data: tuple[Path, Path]
) -> None:
    demos, cache = data
    for args in (
        ["demos", "packing-shapes", "--n", "1", "--out", f"{readonly}/d"],
        ["train", "--tasks", "packing-shapes", "--data", str(demos), "--out", f"{readonly}/t"],
        ["grounding", "train", "--tasks", "packing-shapes", "--data", str(demos), "--out", f"{readonly}/g"],
        ["experiment", "zero-shot", "--out", f"{readonly}/x"],
        ["run", "packing-shapes", "--episodes", "1", "--viz", f"{readonly}/viz"],
    ):
        done = progport(*args, cache=cache)
        _one_line(done, "")
        assert f"{readonly} is not writable" in done.stderr


@pytest.mark.slow
def test_an_unwritable_evaluation_folder_is_one_line(
    progport: Runner, tmp_path: Path, data: tuple[Path, Path]
) -> None:
    """The run folder is writable, its eval folder (a read-only mount) is not."""
    demos, cache = data
    run = tmp_path / "run"
    args = ["train", "--tasks", "packing-shapes", "--demos", "2", "--batch", "2", "--iters", "1",
            "--grounding", "gt", "--data", str(demos), "--out", str(run)]  # fmt: skip
    assert progport(*args, cache=cache).returncode == 0
    for _ in _mount(run / "eval", "ro,size=16k"):
        done = progport("eval", str(run), "--episodes", "1", "--grounding", "gt", cache=cache)
        _one_line(done, "")
        assert str(run / "eval") in done.stderr  # refused up front or when written: one line naming it
