"""Shared helper of the end-to-end CLI tests: run ``progport`` in a subprocess with its own asset cache."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

Runner = Callable[..., "subprocess.CompletedProcess[str]"]


def run_progport(
    *args: str, cache: Path, timeout: int = 600, environ: dict[str, str] | None = None
) -> subprocess.CompletedProcess[str]:
    """``python -m progport.cli ARGS`` with a clean environment (one torch thread, cache in ``cache``), plus
    ``environ``."""
    env = {"PROGPORT_CACHE": str(cache), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1", **(environ or {})}
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        check=False,
    )


@pytest.fixture(scope="session")
def progport() -> Runner:
    """The CLI runner (see ``run_progport``); session-wide, so module fixtures can train with it."""
    return run_progport
