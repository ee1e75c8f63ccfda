"""Every shared helper is named where the layers are described, and file paths named in comments exist."""

from __future__ import annotations

import re
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[2]
LAYER_FILES = {"__init__", "cli"}  # the package itself and the top layer


def helper_modules() -> set[str]:
    """The modules directly under progport/ that belong to no layer (plus the io package)."""
    files = {p.stem for p in (ROOT / "progport").glob("*.py")} - LAYER_FILES
    return {f"progport.{name}" for name in files} | {"progport.io"}


def test_every_helper_is_in_the_import_contract_and_the_architecture_doc() -> None:
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    shared = next(c for c in contracts if c["name"].startswith("Shared helpers"))
    assert helper_modules() <= set(shared["source_modules"])
    doc = (ROOT / "docs" / "architecture.md").read_text()
    listed = doc.split("beside every layer:")[1].split("(helpers)")[0]
    assert {m for m in helper_modules() if m not in listed} == set()


def test_the_shipped_lexicon_names_only_files_that_exist() -> None:
    text = (ROOT / "progport" / "ccg" / "lexicons" / "benchmark.lex").read_text()
    comments = "\n".join(line for line in text.splitlines() if line.lstrip().startswith("#"))
    named = set(re.findall(r"progport/[\w/]+\.\w+", comments))
    assert named, "the header names its sources"
    assert sorted(p for p in named if not (ROOT / p).exists()) == []
