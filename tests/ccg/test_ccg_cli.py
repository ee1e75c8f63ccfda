"""``progport parse`` and ``progport lexicon check`` through the real CLI (CliRunner and the console script)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from progport.ccg.lexicon import default_lexicon_path
from progport.cli import build_app
from progport.dsl import parse_program, program_from_json

RUNNER = CliRunner()
APP = build_app()
FLOWER = "do(goal(filter(scene(), flower), filter(filter(scene(), box), brown), in), pack)"


def test_parse_json_one_object_per_sentence_in_order() -> None:
    result = RUNNER.invoke(
        APP,
        [
            "parse",
            "--json",
            "pack the flower in the brown box",
            "gibberish words",
            "pack the daxy shape into the box",
        ],
    )
    assert result.exit_code == 0, result.output
    lines = [json.loads(line) for line in result.stdout.splitlines()]
    assert [d["text"] for d in lines] == [
        "pack the flower in the brown box",
        "gibberish words",
        "pack the daxy shape into the box",
    ]
    ok, bad, novel = lines
    assert ok["ok"] is True and ok["program_text"] == FLOWER and ok["novel_words"] == [] and ok["score"] == 0
    assert program_from_json(ok["program"]) == parse_program(FLOWER)
    assert {"text", "ok", "program", "program_text", "novel_words", "score"} <= set(ok)
    assert bad["ok"] is False and bad["error"]["message"].startswith("no parse")
    assert {f["text"] for f in bad["error"]["fragments"]} == {"gibberish", "words"}
    assert novel["novel_words"] == ["daxy"] and novel["bootstrapped"][0]["category"] == "N/N"


def test_parse_file_and_stdin(tmp_path: Path) -> None:
    file = tmp_path / "in.txt"
    file.write_text(
        "pack the flower in the brown box\n\n  push the red block into the green square  \n", encoding="utf-8"
    )
    result = RUNNER.invoke(APP, ["parse", "--json", "--file", str(file)])
    assert result.exit_code == 0
    assert [json.loads(x)["ok"] for x in result.stdout.splitlines()] == [True, True]
    result = RUNNER.invoke(APP, ["parse", "--json", "--file", "-"], input="pack the star in the box\n")
    assert result.exit_code == 0 and json.loads(result.stdout)["text"] == "pack the star in the box"


def test_parse_plain_nbest_and_explain() -> None:
    result = RUNNER.invoke(
        APP, ["parse", "--explain", "--nbest", "3", "move the orange ring to the middle of the stand"]
    )
    assert result.exit_code == 0
    out = result.stdout
    assert "program:   do(goal(filter(filter(scene(), ring), orange)" in out
    assert "type:      Plan" in out
    assert "novel:     'orange' bootstrapped as N/N" in out and "novel:     'ring' bootstrapped as N" in out
    assert "derivation:" in out and "[bootstrapped]" in out and "[> forward_application]" in out


def test_parse_json_explain_includes_derivation() -> None:
    result = RUNNER.invoke(APP, ["parse", "--json", "--explain", "pack the flower in the brown box"])
    data = json.loads(result.stdout)
    assert data["derivation"].splitlines()[0].startswith("S  'pack the flower in the brown box'")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["parse", "--nbest", "0", "x"], "error: --nbest must be at least 1, got 0"),
        (
            ["parse", "--file", "/nonexistent/instructions.txt"],
            "error: --file /nonexistent/instructions.txt: no such file",
        ),
        (["parse"], "error: nothing to parse"),
        (
            ["parse", "--lexicon", "/nonexistent.lex", "x"],
            "error: lexicon file /nonexistent.lex does not exist",
        ),
    ],
)
def test_user_errors_exit_2_with_one_line(args: list[str], message: str) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "progport.cli", *args], capture_output=True, text=True, timeout=60, check=False
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == message or proc.stderr.strip().startswith(message)
    assert len(proc.stderr.strip().splitlines()) == 1
    assert proc.stdout == ""


def test_unknown_option_exits_2_with_one_line() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "progport.cli", "parse", "--bogus"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip() == "error: No such option: --bogus"


def test_console_script_batch_with_failures_exits_0(tmp_path: Path) -> None:
    script = Path(sys.executable).parent / "progport"
    if not script.exists():
        pytest.skip("console script not installed next to the interpreter")
    proc = subprocess.run(
        [str(script), "parse", "--json", "pack the flower in the brown box", "the the the"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert [json.loads(x)["ok"] for x in proc.stdout.splitlines()] == [True, False]


def test_lexicon_check_valid_and_invalid(tmp_path: Path) -> None:
    ok = RUNNER.invoke(APP, ["lexicon", "check", str(default_lexicon_path())])
    assert ok.exit_code == 0
    assert "ok: 154 entries" in ok.stdout
    bad = tmp_path / "bad.lex"
    bad.write_text(
        "category S : Plan\ncategory N : Object\nred := N/Q : lambda x. x\nblue := adjective\n",
        encoding="utf-8",
    )
    result = RUNNER.invoke(APP, ["lexicon", "check", str(bad)])
    assert result.exit_code == 2
    lines = result.stdout.splitlines()  # one line per problem, then the summary
    assert lines[0].startswith(f"{bad}:3:10: undeclared category 'Q'")
    assert lines[1].startswith(f"{bad}:4:9: unknown family 'adjective'")
    assert lines[2:] == [f"{bad}: invalid (2 problem(s))"]
