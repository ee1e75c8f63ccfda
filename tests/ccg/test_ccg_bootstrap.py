"""Syntactic bootstrapping: nonce substitution, several unknown words, the prior, margins."""

from __future__ import annotations

import math

import pytest

from progport.ccg import Parser, ParserConfig, lexicon_from_text
from progport.ccg.bootstrap import BootstrapModel
from progport.ccg.categories import bare
from progport.ccg.semantics import constants
from progport.ccg.tokens import Token, is_plural, tokenize
from progport.ccg.tokens import words as split_words
from progport.dsl.program import Call, Constant
from progport.testing.templates import TemplateSentence, covering_sentences

NONCES = ("dax", "wug", "blick", "zorp", "toma")


def _rename(program: Call, old: str, new: str) -> Call:
    args = tuple(
        Constant(a.type, new if a.name == old else a.name)
        if isinstance(a, Constant)
        else _rename(a, old, new)
        for a in program.args
    )
    return Call(program.op, args)


def _nonce_cases() -> list[tuple[TemplateSentence, str]]:
    parser = Parser()
    cases: list[tuple[TemplateSentence, str]] = []
    for sentence in list(covering_sentences("train"))[::3]:
        derivation = parser.parse(sentence.text).derivation
        assert derivation is not None
        content = sorted(
            {
                leaf.text
                for leaf in derivation.leaves()
                if len(leaf.words) == 1 and leaf.text in constants(leaf.meaning)
            }
        )
        cases.extend((sentence, word) for word in content)
    return cases


CASES = _nonce_cases()


def test_nonce_cases_cover_all_kinds_of_content_words() -> None:
    words = {w for _, w in CASES}
    assert {"pack", "push", "in", "to", "left", "middle", "brown", "box", "a", "shape", "front"} <= words
    assert len(CASES) > 200


@pytest.mark.parametrize(("sentence", "word"), CASES, ids=lambda c: c if isinstance(c, str) else c.text)
def test_nonce_substitution_renames_the_constant(
    parser: Parser, sentence: TemplateSentence, word: str
) -> None:
    original = parser.parse(sentence.text)
    assert original.derivation is not None
    tokens = _tokens(parser, sentence.text)
    words = [w.lemma for w in tokens]
    nonce = next(n for n in NONCES if n not in words)
    # the other words as written and the nonce with the word's number ("blocks" -> "daxs"): the
    # number of a noun decides between readings ("the red and blue blocks" is two sets of blocks)
    replaced = " ".join(
        (nonce + ("s" if is_plural(t.surface, t.lemma) else "")) if t.lemma == word else t.surface
        for t in tokens
    )
    result = parser.parse(replaced, nbest=3)
    assert result.ok, (replaced, result.failure)
    assert result.program == _rename(sentence.program, word, nonce), replaced
    assert result.margin is None or result.margin > 0
    learned = {w.position: w.category for w in result.novel_words if w.word == nonce}
    # the bootstrapped category is the original word's category (its sense's: the chart's has the
    # word's number, N[sg])
    expected = {
        leaf.start: str(bare(leaf.category)) for leaf in original.derivation.leaves() if leaf.text == word
    }
    assert learned == expected


def _tokens(parser: Parser, text: str) -> list[Token]:
    return tokenize(text, parser.known)


def test_prior_is_add_alpha_smoothed_shares_of_the_lexicon() -> None:
    text = """
category S : Plan
category N : Object
category NP : Object
category PP : Object -> Goal
family noun := N : filter(scene(), $WORD)
family adj := N/N : lambda x. filter(x, $WORD)
box, bowl, block := noun
red, blue := adj
big := N/N : lambda x. x
the := NP/N : lambda x. x
in := PP/NP : lambda p. lambda o. goal(o, p, in)
pack := (S/PP)/NP : lambda o. lambda g. do(g(o), pack)
"""
    model = BootstrapModel(lexicon_from_text(text), alpha=0.5)
    by = {(str(t.category), str(t.template)): t for t in model.templates}
    # 8 entries in 5 categories: N 3, N/N 3 (2 filter + 1 identity), NP/N 1, PP/NP 1, (S/PP)/NP 1
    noun = by[("N", "filter(scene(), $WORD)")]
    adj = by[("N/N", "lambda x. filter(x, $WORD)")]
    ident = by[("N/N", "lambda x. x")]
    assert math.isclose(math.exp(noun.log_p_category), (3 + 0.5) / (9 + 0.5 * 5))
    assert math.isclose(math.exp(noun.log_p_template), (3 + 0.5) / (3 + 0.5 * 1))
    assert math.isclose(math.exp(adj.log_p_template), (2 + 0.5) / (3 + 0.5 * 2))
    assert math.isclose(math.exp(ident.log_p_template), (1 + 0.5) / (3 + 0.5 * 2))
    assert model.templates[0] in (noun, adj)
    assert [t.log_prior for t in model.templates] == sorted(
        (t.log_prior for t in model.templates), reverse=True
    )


def test_several_unknown_words_jointly(parser: Parser) -> None:
    result = parser.parse("put the white razer mouse in the brown box")
    assert result.ok
    assert [(w.word, w.category) for w in result.novel_words] == [
        ("white", "N/N"),
        ("razer", "N/N"),
        ("mouse", "N"),
    ]
    assert str(result.program).startswith("do(goal(filter(filter(filter(scene(), mouse), razer), white)")


def test_ranking_margin_between_competing_senses(parser: Parser) -> None:
    # "orange ring": orange N/N + ring N beats orange N + ... and any other combination
    result = parser.parse("move the orange ring to the middle of the stand", nbest=3)
    assert result.ok and [w.word for w in result.novel_words] == ["orange", "ring"]
    assert result.margin is None or result.margin > 0.5
    # a verb and an adjective unknown at once
    result = parser.parse("zorp the dax block into the brown box", nbest=3)
    assert result.ok
    assert str(result.program) == (
        "do(goal(filter(filter(scene(), block), dax), filter(filter(scene(), box), brown), in), zorp)"
    )
    assert result.score is not None and result.score < 0


def test_bootstrapping_limits() -> None:
    strict = Parser(config=ParserConfig(max_novel_words=1))
    assert not strict.parse("put the white razer mouse in the brown box").ok
    assert Parser().parse("pack the wug in the box").ok
    off = Parser(config=ParserConfig(bootstrap=False))
    failed = off.parse("pack the wug in the box")
    assert not failed.ok and failed.failure is not None
    assert [u.word for u in failed.failure.unknown_words] == ["wug"]


def test_garbage_words_are_not_bootstrapped_into_a_program(parser: Parser) -> None:
    assert not parser.parse("x1 x2 x3 x4 x5 x6").ok  # more than half unknown
    assert split_words("x1, x2!") == ["x1", ",", "x2"]  # an inner comma is a token
