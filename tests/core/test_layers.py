"""The one-way layers, checked two ways: import-linter's contracts and what importing really loads."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HELPERS = {
    "progport", "progport.errors", "progport.registry", "progport.io", "progport.requirements", "progport.executors",
    "progport.runners",
}  # fmt: skip

PROBE = """
import importlib, json, pkgutil, sys
packages = sys.argv[1].split(",")
for name in packages:
    package = importlib.import_module(name)
    for info in pkgutil.walk_packages(package.__path__, name + "."):
        importlib.import_module(info.name)
loaded = sorted({".".join(m.split(".")[:2]) for m in sys.modules if m.startswith("progport")})
heavy = sorted(m for m in ("torch", "pybullet", "open_clip", "gymnasium") if m in sys.modules)
print(json.dumps({"loaded": loaded, "heavy": heavy}))
"""


def loaded_by(packages: list[str]) -> dict[str, list[str]]:
    """Top-level progport packages and heavy libraries loaded by importing every module of ``packages``."""
    done = subprocess.run(
        [sys.executable, "-c", PROBE, ",".join(packages)],
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_symbolic_core_loads_only_itself_and_no_heavy_library() -> None:
    result = loaded_by(["progport.core", "progport.dsl", "progport.ccg"])
    assert set(result["loaded"]) - HELPERS == {"progport.core", "progport.dsl", "progport.ccg"}
    assert result["heavy"] == []


def test_backends_load_nothing_of_the_benchmark_the_parser_or_the_cli() -> None:
    loaded = set(loaded_by(["progport.backends"])["loaded"])
    assert not loaded & {
        "progport.tasks",
        "progport.ccg",
        "progport.cli",
        "progport.commands",
        "progport.pipeline",
    }


def test_benchmark_loads_nothing_of_the_parser_backends_or_pipeline() -> None:
    loaded = set(loaded_by(["progport.tasks"])["loaded"])
    assert not loaded & {
        "progport.ccg",
        "progport.dsl",
        "progport.backends",
        "progport.pipeline",
        "progport.cli",
    }


def test_import_linter_contracts_hold() -> None:
    """``lint-imports`` (the contracts in pyproject.toml, no import cycle across layers) passes."""
    command = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    if command is None:
        pytest.fail("lint-imports is not installed: pip install -e '.[dev]'")
    done = subprocess.run([command], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stdout[-3000:]
    assert "0 broken" in done.stdout
