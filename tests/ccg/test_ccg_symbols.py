"""Symbols and marks are never dropped from instructions (issue 27, item 15a): "pack the 🟥 block"
picked any block, the emoji having vanished in the tokeniser."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from progport.ccg import Parser
from progport.ccg.tokens import words
from progport.cli import build_app

RUNNER = CliRunner()


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("pack the 🟥 block", ["pack", "the", "🟥", "block"]),
        ("put the ★ in the box!", ["put", "the", "★", "in", "the", "box"]),
        ("red🟥🟥 box", ["red", "🟥🟥", "box"]),  # one run of symbols, apart from the word before it
        ("the 👩\u200d🔬 and 👍🏽 and 🇫🇷", ["the", "👩\u200d🔬", "and", "👍🏽", "and", "🇫🇷"]),
        ("pack the red block → box", ["pack", "the", "red", "block", "→", "box"]),
        ("a + b", ["a", "+", "b"]),
        ("pack the नीला block", ["pack", "the", "नीला", "block"]),  # vowel signs split the word before
        ("keycap 1\ufe0f\u20e3 here", ["keycap", "1\ufe0f\u20e3", "here"]),
        ("x,🟥,y", ["x", ",", "🟥", ",", "y"]),
        ("pack the `red` block.", ["pack", "the", "red", "block"]),  # the grave accent quotes
        ("café — naïve; 日本", ["café", "naïve", "日本"]),  # punctuation still vanishes
        ("\u0301alone", ["alone"]),  # a mark with nothing before it is nothing
    ],
)
def test_symbols_are_tokens_and_marks_stay_in_their_word(text: str, expected: list[str]) -> None:
    assert words(text) == expected


def test_an_emoji_is_an_unknown_word_not_a_vanished_one() -> None:
    parser = Parser()
    plain = parser.parse("pack the block in the brown box")
    result = parser.parse("pack the 🟥 block in the brown box")
    assert result.ok and result.program != plain.program
    assert [w.word for w in result.novel_words] == ["🟥"]
    assert result.program_text == 'do(goal(filter(filter(scene(), block), "🟥"), filter(filter(scene(), box), brown), in), pack)'
    failed = parser.parse("pack the + block")
    assert failed.failure is not None and [u.word for u in failed.failure.unknown_words] == ["+"]


def test_a_learned_symbol_loads_back(tmp_path: Path) -> None:
    app, learned = build_app(), tmp_path / "me.json"
    for _ in range(2):  # the second run loads the word the first one wrote
        done = RUNNER.invoke(app, ["parse", "--json", "--learn", str(learned), "pack the 🟥 block in the brown box"])
        assert done.exit_code == 0, done.output
        assert json.loads(done.output.splitlines()[-1])["ok"]
    assert [w["word"] for w in json.loads(learned.read_text(encoding="utf-8"))["words"]] == ["🟥"]
    check = RUNNER.invoke(app, ["lexicon", "check", str(learned)])
    assert check.exit_code == 0 and "ok: 1 learned words" in check.output, check.output
