"""Every instruction template of the 16 tasks parses to exactly its expected program (train and test words)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from progport.ccg import Parser
from progport.dsl.program import Call
from progport.tasks.instruction_sets import templates
from progport.testing.templates import (
    BUILDERS,
    TemplateSentence,
    chained,
    chained_sentences,
    covering_sentences,
    sample_sentences,
)

TRAIN = list(covering_sentences("train"))
TEST = list(covering_sentences("test"))


def test_generator_covers_every_template() -> None:
    assert set(BUILDERS.names()) == set(templates())  # every built-in task has its expected programs
    assert {s.task for s in TRAIN} == set(templates()) == {s.task for s in TEST}


@pytest.mark.parametrize("sentence", TRAIN, ids=lambda s: s.text)
def test_train_sentences_have_exactly_one_program(parser: Parser, sentence: TemplateSentence) -> None:
    result = parser.parse(sentence.text, nbest=5)
    assert result.ok, result.failure
    assert result.program == sentence.program
    assert len(result.readings) == 1
    novel = {w.word for w in result.novel_words}
    assert novel <= {"ring"}  # the towers-of-hanoi ring is bootstrapped in every split (by design)


@pytest.mark.parametrize("sentence", TEST, ids=lambda s: s.text)
def test_test_split_sentences_parse_through_bootstrapping(parser: Parser, sentence: TemplateSentence) -> None:
    result = parser.parse(sentence.text, nbest=5)
    assert result.ok, result.failure
    assert result.program == sentence.program
    assert result.margin is None or result.margin > 0  # a unique best program


def test_chained_instructions(parser: Parser) -> None:
    for sentence in chained_sentences("train"):
        result = parser.parse(sentence.text, nbest=3)
        assert result.program == sentence.program and len(result.readings) == 1, sentence.text
    three = chained(chained(TRAIN[0], TRAIN[40]), TRAIN[80])
    result = parser.parse(three.text, nbest=5)
    assert result.ok and result.program is not None and result.program.op == "action_concat"
    # "and then" is associative: both bracketings are one right-nested program with two derivations
    assert len(result.readings) == 1 and result.readings[0].derivations >= 2 and not result.near_tie
    assert result.program == Call("action_concat", (TRAIN[0].program, chained(TRAIN[40], TRAIN[80]).program))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["train", "test"]))
def test_random_template_sentences(seed: int, split: str) -> None:
    parser = _shared_parser()
    for sentence in sample_sentences(np.random.default_rng(seed), 3, split):
        result = parser.parse(sentence.text, nbest=2)
        assert result.program == sentence.program, sentence.text
        assert result.margin is None or result.margin > 0


_PARSER: list[Parser] = []


def _shared_parser() -> Parser:
    if not _PARSER:
        _PARSER.append(Parser())
    return _PARSER[0]
