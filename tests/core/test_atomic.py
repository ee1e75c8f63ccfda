"""Atomic writes leave either the old or the new file; paths cannot escape the output folder."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from types import FrameType

import pytest

from progport.errors import ConfigError
from progport.io.atomic import atomic_open, atomic_write_bytes, inside, sha256_bytes, sha256_file


def test_atomic_write_replaces_content(tmp_path: Path) -> None:
    target = tmp_path / "sub" / "f.bin"
    atomic_write_bytes(target, b"one")
    atomic_write_bytes(target, b"two")
    assert target.read_bytes() == b"two"
    assert sha256_file(target) == sha256_bytes(b"two")
    assert [p.name for p in target.parent.iterdir()] == ["f.bin"]


def test_interrupted_write_keeps_old_file(tmp_path: Path) -> None:
    target = tmp_path / "f.bin"
    atomic_write_bytes(target, b"old")
    with pytest.raises(KeyboardInterrupt), atomic_open(target) as handle:
        handle.write(b"half")
        raise KeyboardInterrupt
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.bin"]


def test_inside_refuses_escapes(tmp_path: Path) -> None:
    assert inside(tmp_path, "a/b.png") == (tmp_path / "a" / "b.png").resolve()
    with pytest.raises(ConfigError, match="leaves the output folder"):
        inside(tmp_path, "../evil.png")
    with pytest.raises(ConfigError):
        inside(tmp_path, "/etc/passwd")


def test_written_files_get_the_usual_mode(tmp_path: Path) -> None:
    import os

    target = tmp_path / "f.bin"
    atomic_write_bytes(target, b"x")
    mask = os.umask(0o022)
    os.umask(mask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~mask


def _interrupt_at_line(n: int, work: Callable[[], None]) -> bool:
    """Run ``work`` with a KeyboardInterrupt raised at its ``n``-th executed line (as a signal could); True if it fired."""
    seen = 0
    fired = False

    def tracer(frame: FrameType, event: str, arg: object) -> Callable[..., object] | None:
        nonlocal seen, fired
        if event == "line" and not fired:
            seen += 1
            if seen == n:
                fired = True
                raise KeyboardInterrupt
        return tracer

    previous = sys.gettrace()
    sys.settrace(tracer)
    try:
        work()
    except KeyboardInterrupt:
        pass
    finally:
        sys.settrace(previous)
    return fired


def test_an_interrupt_at_any_line_leaves_the_old_or_the_new_file_and_no_temporary(tmp_path: Path) -> None:
    target = tmp_path / "f.bin"
    n = 0
    while True:
        n += 1
        atomic_write_bytes(target, b"old")
        fired = _interrupt_at_line(n, lambda: atomic_write_bytes(target, b"new"))
        assert target.read_bytes() in (b"old", b"new"), n
        assert [p.name for p in tmp_path.iterdir()] == ["f.bin"], f"left by an interrupt at line event {n}"
        if not fired:
            break
    assert n > 20  # the write really ran through many interruptible points


def test_a_symlink_is_written_through_and_kept(tmp_path: Path) -> None:
    """Issue 27, item 4: the link stays a link, its target gets the new content."""
    real = tmp_path / "real" / "f.json"
    real.parent.mkdir()
    real.write_bytes(b"old")
    link = tmp_path / "link.json"
    link.symlink_to(real)
    atomic_write_bytes(link, b"new")
    assert link.is_symlink() and link.readlink() == real
    assert real.read_bytes() == b"new"
    assert sorted(p.name for p in real.parent.iterdir()) == ["f.json"]  # no temporary left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "real"]


def test_a_dangling_symlink_creates_its_target(tmp_path: Path) -> None:
    link, real = tmp_path / "link", tmp_path / "later"
    link.symlink_to(real)
    atomic_write_bytes(link, b"x")
    assert link.is_symlink() and real.read_bytes() == b"x"


def test_an_existing_files_mode_is_kept(tmp_path: Path) -> None:
    """Issue 27, item 4: a mode-600 file stays 600 (and 640 stays 640) when rewritten."""
    import os

    for mode in (0o600, 0o640, 0o444):
        target = tmp_path / f"f{mode:o}"
        target.write_bytes(b"old")
        os.chmod(target, mode)
        atomic_write_bytes(target, b"new")
        assert target.read_bytes() == b"new" and target.stat().st_mode & 0o777 == mode
