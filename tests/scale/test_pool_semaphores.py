"""A closed work pool leaks no named semaphore (issue 27, round 3, item A3): ``run --workers 2
--grounding learned`` printed "resource_tracker: There appear to be 2 leaked semaphore objects" at
exit. Each worker's sentence encoder makes tqdm's multiprocessing lock, and the pool ended its
workers by SIGTERM, which skips the exit handlers that unlink it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = """
import sys, time
from pathlib import Path
from progport.runners import ProcessPool
from progport.testing.units import HoldTqdmLock

if __name__ == "__main__":
    busy, folder = sys.argv[1] == "busy", Path(sys.argv[2])
    units = [0.0, 60.0, 60.0] if busy else [0.0] * 4
    with ProcessPool(2) as pool:
        for _ in pool.map(HoldTqdmLock(folder), units):
            if busy:  # as on Ctrl-C: close with both workers in a unit, each holding its lock
                deadline = time.monotonic() + 60
                while len(list(folder.glob("lock-*"))) < 2 and time.monotonic() < deadline:
                    time.sleep(0.05)
                break
"""


@pytest.mark.parametrize("state", ["idle", "busy"])
def test_a_pool_closed_idle_or_busy_leaks_no_semaphore(tmp_path: Path, state: str) -> None:
    pytest.importorskip("tqdm")
    script = tmp_path / "pool.py"
    script.write_text(SCRIPT)
    done = subprocess.run(
        [sys.executable, str(script), state, str(tmp_path)], capture_output=True, text=True, timeout=120,
        check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert list(tmp_path.glob("lock-*")), "no worker made its lock"
    assert "leaked" not in done.stderr, done.stderr


@pytest.mark.slow
def test_run_with_learned_grounding_on_two_workers_leaks_nothing(tmp_path: Path) -> None:
    args = ["run", "put-blocks-in-bowls", "--workers", "2", "--grounding", "learned", "--episodes", "2"]
    done = subprocess.run(
        [sys.executable, "-m", "progport.cli", *args],
        capture_output=True, text=True, timeout=600, check=False, cwd=tmp_path,
        env={"PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1", "PROGPORT_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "leaked" not in done.stderr, done.stderr
    assert "Traceback" not in done.stderr, done.stderr
