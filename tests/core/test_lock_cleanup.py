"""A run that fails under its folder's lock leaves no folder it made and left bare (issue 27, round 3,
item A2): the lock is taken (making ``--out``), then a check fails; nothing but ``.progport.lock`` stays."""

from __future__ import annotations

from pathlib import Path

import pytest

from progport.errors import DataError
from progport.io.lock import LOCK_FILE, folder_lock


def _fail_in(folder: Path) -> None:
    with pytest.raises(DataError), folder_lock(folder, "train"):
        assert (folder / LOCK_FILE).is_file()
        raise DataError("a damaged input")


def test_a_failed_run_removes_the_folders_its_lock_made(tmp_path: Path) -> None:
    _fail_in(tmp_path / "a" / "b" / "run")
    assert list(tmp_path.iterdir()) == []


def test_a_failed_run_keeps_a_folder_that_was_there_or_holds_something(tmp_path: Path) -> None:
    there = tmp_path / "there"
    there.mkdir()
    _fail_in(there)
    assert [p.name for p in there.iterdir()] == [LOCK_FILE]
    assert (there / LOCK_FILE).read_text() == ""  # released: it names no holder
    written = tmp_path / "new" / "run"
    with pytest.raises(KeyboardInterrupt), folder_lock(written, "train"):
        (written / "metrics.csv").write_text("iteration\n")
        raise KeyboardInterrupt
    assert sorted(p.name for p in written.iterdir()) == [LOCK_FILE, "metrics.csv"]


def test_a_finished_run_keeps_its_folder_and_an_inner_failure_its_outer_lock(tmp_path: Path) -> None:
    run = tmp_path / "run"
    with folder_lock(run, "demos import"):
        _fail_in(run)  # re-entrant: the outer hold still owns the folder
        assert (run / LOCK_FILE).is_file()
    assert [p.name for p in run.iterdir()] == [LOCK_FILE]

