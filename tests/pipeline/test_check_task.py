"""``check_task`` and ``progport check-task``: every registered task's instructions parse and type-check."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from progport.ccg import Parser, load_lexicon
from progport.pipeline.check_task import NO_TEMPLATE, check_determinism, check_instructions, missing_words
from progport.tasks.library.put_blocks_in_bowls import PutBlocksInBowls
from progport.tasks.registry import get_task, task_names
from progport.tasks.task import Task


@pytest.fixture(scope="module")
def parser() -> Parser:
    return Parser(load_lexicon())


@pytest.mark.parametrize("task", task_names())
def test_every_registered_task_instruction_parses_and_typechecks(parser: Parser, task: str) -> None:
    check = check_instructions(task, parser)
    assert check.ok, check.detail


@pytest.mark.parametrize("task", task_names())
def test_every_registered_tasks_words_are_known_to_the_shipped_lexicon(parser: Parser, task: str) -> None:
    """The lexicon's coverage follows the registry: each word a task declares it brings is in it."""
    assert missing_words(get_task(task).words, parser.lexicon) == []


def test_missing_words_accepts_plurals_and_vocabulary_words(parser: Parser) -> None:
    words = ("blocks", "objects", "hexagon", "Pack", "zorble", "frobnicate")
    assert missing_words(words, parser.lexicon) == ["zorble", "frobnicate"]


class _UnknownWord(PutBlocksInBowls):
    words = ("put", "zorble")


class _NoTemplate(PutBlocksInBowls):
    template = ""


class _OwnSlotWithoutFillers(PutBlocksInBowls):
    template = "put the {pick_color} blocks in the {height} bowl"


class _UnparsableTemplate(PutBlocksInBowls):
    template = "the {pick_color} in in a {place_color}"


@pytest.mark.parametrize(
    ("cls", "detail"),
    [
        (_UnknownWord, "the task's words 'zorble' are not in the lexicon"),
        (_NoTemplate, NO_TEMPLATE),
        (_OwnSlotWithoutFillers, "train: template slot {height} is not a shared slot"),
        (_UnparsableTemplate, "train: 'the blue in in a yellow' does not parse (no parse: it splits into 6"),
    ],
)
def test_instruction_check_names_what_is_wrong(parser: Parser, cls: type[Task], detail: str) -> None:
    check = check_instructions(cls, parser)
    assert not check.ok
    assert check.detail.startswith(detail), check.detail
    assert "\n" not in check.detail and "ParseFailure(" not in check.detail  # one readable line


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
