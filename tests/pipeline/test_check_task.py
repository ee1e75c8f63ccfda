"""``check_task`` and ``progport check-task``: every registered task's instructions parse and type-check."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from progport.ccg import Parser, load_lexicon
from progport.pipeline.check_task import check_determinism, check_instructions
from progport.tasks.registry import task_names


@pytest.fixture(scope="module")
def parser() -> Parser:
    return Parser(load_lexicon())


@pytest.mark.parametrize("task", task_names())
def test_every_registered_task_instruction_parses_and_typechecks(parser: Parser, task: str) -> None:
    check = check_instructions(task, parser)
    assert check.ok, check.detail


def test_determinism_check_passes_for_a_task(tmp_path: Path) -> None:
    check = check_determinism("put-blocks-in-bowls", 0, str(tmp_path))
    assert check.ok, check.detail


def _progport(cache: Path, *args: str) -> subprocess.CompletedProcess[str]:
    code = "from progport.cli import main; main()"
    env = {**os.environ, "PROGPORT_CACHE": str(cache)}
    return subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120, check=False, env=env
    )


def test_cli_check_task_two_seeds_json(tmp_path: Path) -> None:
    done = _progport(tmp_path, "check-task", "put-blocks-in-bowls", "--seeds", "2", "--json")
    assert done.returncode == 0, done.stderr
    rows = [json.loads(line) for line in done.stdout.splitlines()]
    assert [r.get("check") for r in rows] == ["instructions", "determinism", "oracle", None]
    assert all(r["ok"] for r in rows)
    assert rows[2]["detail"].startswith("2/2 train seeds succeed")
    assert rows[-1] == {"task": "put-blocks-in-bowls", "ok": True}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("no-such-task",), "error: unknown task 'no-such-task'"),
        (("align-rope", "--seeds", "0"), "error: --seeds must be between 1 and 1000, got 0"),
    ],
)
def test_cli_check_task_refuses_bad_input(tmp_path: Path, args: tuple[str, ...], message: str) -> None:
    done = _progport(tmp_path, "check-task", *args)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1].startswith(message)
    assert done.stdout == ""
