"""Tokeniser and lexicon-driven lemmatiser."""

from __future__ import annotations

import pytest

from progport.ccg import Parser
from progport.ccg.tokens import lemmatize, words


@pytest.mark.parametrize(
    ("word", "lemma"),
    [
        ("blocks", "block"),
        ("objects", "object"),
        ("boxes", "box"),
        ("glass", "glass"),
        ("glasses", "glass"),
        ("scissors", "scissors"),
        ("bus", "bus"),
        ("buses", "bus"),
        ("plus", "plus"),
        ("hammers", "hammer"),  # unknown: plain plural
        ("daxies", "daxy"),
        ("lens", "len"),  # unknown and not -ss/-us/-is: the rule is conservative, not a dictionary
        ("mice", "mouse"),
        ("gas", "gas"),
        ("chorus", "chorus"),
        ("is", "is"),
    ],
)
def test_lemmas(parser: Parser, word: str, lemma: str) -> None:
    assert lemmatize(word, parser.known) == lemma


def test_words_are_normalised() -> None:
    assert words("Pack the RED, blocks!") == [
        "pack",
        "the",
        "red",
        ",",
        "blocks",
    ]  # an inner comma is a token
    assert words(", please,, pack it ,") == ["please", ",", "pack", "it"]  # not at the ends, not twice
    assert words("pack the box, please.") == ["pack", "the", "box", ",", "please"]
    assert words("ＰＡＣＫ the box") == ["pack", "the", "box"]  # NFKC folds full-width letters
    assert words("café — naïve; 日本") == ["café", "naïve", "日本"]
    assert words("don't_stop") == ["don", "t", "stop"]
    assert len(words("x" * 1000)[0]) == 64
