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
from progport.errors import DataError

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
    assert "ok: 223 entries" in ok.stdout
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


def test_parse_learn_keeps_bootstrapped_words_for_later_parses(tmp_path: Path) -> None:
    learned = tmp_path / "me.json"
    first = RUNNER.invoke(
        APP, ["parse", "--json", "--learn", str(learned), "pack the daxy block in the brown box"]
    )
    assert first.exit_code == 0, first.output
    assert json.loads(first.stdout)["novel_words"] == ["daxy"]
    data = json.loads(learned.read_text(encoding="utf-8"))
    assert data["words"] == [
        {"word": "daxy", "category": "N/N", "semantics": "lambda x. filter(x, daxy)", "count": 1}
    ]
    # next time the word is known (nothing bootstrapped) and its count goes up; a sentence that
    # needs another sense of it falls back to bootstrapping and learns that sense too
    again = RUNNER.invoke(
        APP,
        [
            "parse",
            "--json",
            "--learn",
            str(learned),
            "put the daxy block in the green bowl",
            "pack the daxy in the box",
        ],
    )
    assert again.exit_code == 0, again.output
    known, other = (json.loads(line) for line in again.stdout.splitlines())
    assert known["ok"] and known["novel_words"] == [] and "daxy" in known["program_text"]
    assert other["ok"] and other["bootstrapped"][0]["category"] == "N"
    words = {(w["category"], w["count"]) for w in json.loads(learned.read_text(encoding="utf-8"))["words"]}
    assert words == {("N/N", 2), ("N", 1)}
    check = RUNNER.invoke(APP, ["lexicon", "check", str(learned)])
    assert check.exit_code == 0 and "ok: 2 learned words (3 sightings)" in check.stdout
    based = RUNNER.invoke(APP, ["lexicon", "check", str(learned), "--lexicon", str(default_lexicon_path())])
    assert based.exit_code == 0 and based.stdout == check.stdout


def test_lexicon_check_learned_file_problems(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    words = [
        {"word": "zz", "category": "N/Q", "semantics": "filter(scene(), zz)", "count": 1},
        {"word": "yy", "category": "N", "semantics": "lambda x. x", "count": 2},
        {"word": "red", "category": "N/N", "semantics": "lambda x. filter(x, red)", "count": 1},
    ]
    bad.write_text(json.dumps({"format": "progport-learned-lexicon", "version": 1, "words": words}))
    result = RUNNER.invoke(APP, ["lexicon", "check", str(bad)])
    assert result.exit_code == 2
    lines = result.stdout.splitlines()
    assert (
        lines[0]
        == f"{bad}: word 1 ('zz'): undeclared category 'Q' (declared: GOALS, GOALS3, N, NP, NR, PLACE, PP, PPF, PPOF, S)"
    )
    assert lines[1].startswith(f"{bad}: word 2 ('yy'): 'yy' := N: lambda x. x has type")
    assert lines[2].startswith(f"{bad}: word 3 ('red'): duplicate sense of 'red'")
    assert lines[3] == f"{bad}: invalid (3 problem(s))"
    parse = RUNNER.invoke(APP, ["parse", "--learn", str(bad), "pack the box"])
    assert isinstance(parse.exception, DataError)  # the console script prints it as 'error: ...', exit 2
    assert "invalid learned lexicon" in str(parse.exception) and "word 1 ('zz')" in str(parse.exception)
    bad.write_text('{"format": "something else"}')
    result = RUNNER.invoke(APP, ["lexicon", "check", str(bad)])
    assert result.exit_code == 2 and "not a learned lexicon" in result.stdout
    missing = RUNNER.invoke(APP, ["lexicon", "check", str(tmp_path / "none.json")])
    assert missing.exit_code == 2 and "no such file" in missing.stdout


def test_parse_learn_refuses_an_unwritable_file_before_parsing(tmp_path: Path) -> None:
    from progport.errors import ConfigError

    for target, message in (
        (tmp_path / "no" / "dir.json", "no directory"),
        (tmp_path, "is a directory"),
    ):
        result = RUNNER.invoke(APP, ["parse", "--learn", str(target), "pack the daxy in the box"])
        assert isinstance(result.exception, ConfigError) and message in str(result.exception)
        assert result.stdout == ""  # nothing parsed
