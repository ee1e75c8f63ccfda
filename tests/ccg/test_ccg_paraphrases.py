"""Everyday phrasings: the issue's failing examples, a paraphrase set with per-family rates, a property test."""

from __future__ import annotations

import random
from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paraphrases import FAMILIES, REGRESSIONS, Paraphrase, paraphrase_set

from progport.ccg import Parser
from progport.tasks import instructions as ins
from progport.testing.templates import TemplateSentence, covering_sentences

TEMPLATE_SENTENCES = [*covering_sentences("train"), *covering_sentences("test")]


@pytest.mark.parametrize("case", REGRESSIONS, ids=lambda c: f"{c.family}: {c.text}")
def test_regression(parser: Parser, case: Paraphrase) -> None:
    result = parser.parse(case.text)
    assert result.ok, result.failure
    assert result.program == case.program, str(result.program)


def test_unknown_words_bootstrap_in_new_frames(parser: Parser) -> None:
    result = parser.parse("could you pack the blue hexagon in the box to the left of the star?")
    assert result.ok and [(w.word, w.category) for w in result.novel_words] == [("hexagon", "N")]
    result = parser.parse("please put the daxy block in the bowl that is purple")
    assert result.ok and {w.word: w.category for w in result.novel_words} == {"daxy": "N/N", "purple": "N/N"}


def test_generic_nouns_never_bootstrap() -> None:
    # "object := N : scene()" and "place := verb(put)" are not templates an unknown word can take
    from progport.ccg.bootstrap import BootstrapModel
    from progport.ccg.lexicon import load_lexicon

    templates = {(str(t.category), str(t.template)) for t in BootstrapModel(load_lexicon()).templates}
    assert ("N", "scene()") not in templates
    assert not any("put" in template and "$WORD" not in template for _, template in templates)


def test_paraphrase_set_rates(parser: Parser) -> None:
    cases = paraphrase_set()
    assert len(cases) >= 300 and len({c.text for c in cases}) == len(cases)
    assert {task for c in cases for task in c.tasks} == set(ins.TEMPLATES)  # all 16 tasks
    total: Counter[str] = Counter()
    exact: Counter[str] = Counter()
    wrong = []
    for case in cases:
        result = parser.parse(case.text)
        total[case.family] += 1
        if result.ok and result.program == case.program:
            exact[case.family] += 1
        else:
            wrong.append(case.text)
    rates = {family: exact[family] / total[family] for family in total}
    assert set(rates) == {*FAMILIES, "sequences"}
    assert sum(exact.values()) / sum(total.values()) >= 0.95, wrong
    assert all(rate >= 0.95 for rate in rates.values()), (rates, wrong)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    st.sampled_from(TEMPLATE_SENTENCES),
    st.sampled_from(sorted(FAMILIES)),
    st.integers(0, 2**16),
)
def test_paraphrases_keep_the_template_program(
    parser: Parser, sentence: TemplateSentence, family: str, seed: int
) -> None:
    text = FAMILIES[family](sentence.text, random.Random(seed))
    if text is None:
        return
    result = parser.parse(text)
    assert result.ok and result.program == sentence.program, (text, result.failure)


@pytest.mark.parametrize("task", sorted(ins.TEMPLATES))
def test_every_template_keeps_its_program_under_every_rewrite(parser: Parser, task: str) -> None:
    sentences = [s for s in TEMPLATE_SENTENCES if s.task == task]
    rewritten = 0
    for i, sentence in enumerate(sentences):
        for family, rewrite in FAMILIES.items():
            text = rewrite(sentence.text, random.Random(i))
            if text is None:
                continue
            rewritten += 1
            result = parser.parse(text)
            assert result.ok and result.program == sentence.program, (family, text, result.failure)
    assert rewritten >= 2 * len(sentences)  # politeness and case apply to every sentence
