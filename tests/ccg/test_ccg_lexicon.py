"""Lexicon loading: the shipped lexicon's contents and every load-time check with file:line:column."""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from paraphrases import all_paraphrases

from progport.ccg import CONJ, EMPTY, Lexicon, LexiconError, Parser, lexicon_from_text, load_lexicon
from progport.ccg.lexicon import default_lexicon_path
from progport.core import vocabulary
from progport.errors import DataError
from progport.testing.templates import chained_sentences, covering_sentences

HEADER = "category S : Plan\ncategory N : Object\ncategory NP : Object\n"


def test_shipped_lexicon_has_no_test_only_word(lexicon: Lexicon) -> None:
    forbidden = vocabulary.test_only_words()
    assert forbidden  # the split lists are not empty
    assert not (lexicon.words & forbidden), sorted(lexicon.words & forbidden)
    assert "ring" not in lexicon.words and "hexagon" not in lexicon.words


def test_shipped_lexicon_senses(lexicon: Lexicon) -> None:
    a = {str(e.category): e for e in lexicon.senses("a")}
    assert set(a) == {"NP/N", "N/N"} and a["NP/N"].weight > a["N/N"].weight
    assert [str(e.semantics) for e in lexicon.senses("and") if e.category == CONJ] == [
        "obj_union",
        "action_concat",
    ]
    assert len(lexicon.senses("and")) == 4  # objects, clauses, two and three goals under one verb
    assert [str(e.category) for e in lexicon.senses(",")][:2] == ["conj", "empty"]  # lists, or nothing
    assert lexicon.senses("and then")[0].category == CONJ
    assert lexicon.senses("pile of")[0].category == EMPTY
    into = lexicon.senses("into")[0]
    assert str(into.semantics) == "lambda p. lambda o. goal(o, p, in)" and into.family == "prep"
    assert all(e.source.path == str(default_lexicon_path()) for e in lexicon)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        (HEADER + "red := N/N : lambda x. filter(x, red\n", "x.lex:4:37: unexpected end of line, expected"),
        (HEADER + "red := N/Q : lambda x. filter(x, red)\n", "x.lex:4:10: undeclared category 'Q'"),
        (
            HEADER + "red := N/N : filter(scene(), red)\n",
            "x.lex:4:1: 'red' := N/N: filter(scene(), red) has type Object",
        ),
        (HEADER + "red := adjective\n", "x.lex:4:8: unknown family 'adjective'"),
        (
            HEADER + "red := N/N : lambda x. filter(x, $WORD)\n",
            "x.lex:4:34: $WORD is only allowed in family templates",
        ),
        (
            HEADER + "red := N : filter(scene(), red)\nred := N : filter(scene(), red)\n",
            "x.lex:5:1: duplicate sense of 'red' (first at x.lex:4:1)",
        ),
        (HEADER + "red := N : filter(scene(), red) @ 0\n", "x.lex:4:35: weight must be a positive number"),
        (
            HEADER + "and := conj : filter\n",
            "x.lex:4:1: a conj entry's semantics must name a binary operation",
        ),
        (HEADER + "Red := N : filter(scene(), red)\n", "x.lex:4:1: 'Red' is not a lower-case word"),
        (HEADER + "family adj := N/N : lambda x. goal(x, x, $WORD)\n", "x.lex:4:1: family 'adj' (N/N)"),
        (
            HEADER + "category N : Object\nred := N : filter(scene(), red)\n",
            "x.lex:4:1: category N is declared twice",
        ),
        (
            HEADER + "category conj : Object\nred := N : filter(scene(), red)\n",
            "'conj' is a built-in category",
        ),
        ("category N : Object\nred := N : filter(scene(), red)\n", "declares no start category S"),
        (
            HEADER + "red := N/empty : lambda x. x\n",
            "x.lex:4:10: built-in category 'empty' cannot be part of a category",
        ),
        (
            HEADER + "red := N : filtr(scene(), red)\n",
            "x.lex:4:12: unknown DSL operation 'filtr'; did you mean 'filter'?",
        ),
        (HEADER + "category T : Obj\n", "x.lex:4:14: unknown DSL type 'Obj'"),
        (HEADER + "category T[sex] : Object\n", "x.lex:4:12: unknown feature [sex] of category T"),
        (HEADER + "red := N[sg] : filter(scene(), red)\n", "x.lex:4:8: category N has no feature [sg]"),
        (
            "category S : Plan\ncategory N[num] : Object\nred := N[du] : filter(scene(), red)\n",
            "x.lex:3:8: category N has no feature [du] (its features: one of sg, pl)",
        ),
    ],
)
def test_load_errors_name_file_line_column(text: str, fragment: str) -> None:
    with pytest.raises(LexiconError) as info:
        lexicon_from_text(text, "x.lex")
    assert any(fragment in e for e in info.value.errors), info.value.errors
    assert "^" in str(info.value)  # caret context


def test_all_problems_are_reported_at_once() -> None:
    text = HEADER + "red := N/Q : lambda x. x\nblue := adjective\ngreen := N : filter(scene(), green) @ 0\n"
    with pytest.raises(LexiconError) as info:
        lexicon_from_text(text, "x.lex")
    assert [e.split(":")[1] for e in info.value.errors] == ["4", "5", "6"]


def test_missing_file_is_a_data_error(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="does not exist"):
        load_lexicon(tmp_path / "nope.lex")


def test_permuting_the_lexicon_changes_nothing(lexicon: Lexicon) -> None:
    lines = default_lexicon_path().read_text(encoding="utf-8").splitlines()
    body = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
    random.Random(7).shuffle(body)
    shuffled = Parser(lexicon_from_text("\n".join(body) + "\n", "shuffled.lex"))
    original = Parser(lexicon)
    for sentence in list(covering_sentences("train"))[::7] + list(covering_sentences("test"))[::9]:
        a, b = original.parse(sentence.text, nbest=3), shuffled.parse(sentence.text, nbest=3)
        assert [r.program for r in a.readings] == [r.program for r in b.readings], sentence.text
        assert [round(r.score, 9) for r in a.readings] == [round(r.score, 9) for r in b.readings]


def test_every_entry_is_used_by_some_generated_sentence(parser: Parser, lexicon: Lexicon) -> None:
    used: set[str] = set()
    for split in ("train", "test"):
        for sentence in [*covering_sentences(split), *chained_sentences(split)]:
            result = parser.parse(sentence.text)
            assert result.ok, sentence.text
            used |= {leaf.source for leaf in result.best.derivation.leaves() if leaf.source}
    for case in all_paraphrases():  # the everyday phrasings (tests/ccg/paraphrases.py)
        result = parser.parse(case.text)
        assert result.ok, case.text
        used |= {leaf.source for leaf in result.best.derivation.leaves() if leaf.source}
    unused = [str(e) + f"  ({e.source})" for e in lexicon if str(e.source) not in used]
    assert not unused, "lexicon entries no generated sentence uses:\n" + "\n".join(unused)
