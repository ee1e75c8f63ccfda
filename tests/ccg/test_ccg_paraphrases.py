"""Everyday phrasings: the issue's failing examples, a paraphrase set with per-family rates, a property test."""

from __future__ import annotations

import random
from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paraphrases import FAMILIES, REGRESSIONS, Paraphrase, paraphrase_set

from progport.ccg import Parser
from progport.dsl.program import Call, action
from progport.tasks.instruction_sets import templates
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


def test_unknown_words_bootstrap_in_everyday_frames(parser: Parser) -> None:
    cases = {
        "put the red block in the brown container": ("container", "N"),
        "can you push the blue block into the green patch?": ("patch", "N"),
        "please pack the rubber duck in the brown box": ("rubber", "N/N"),
    }
    for text, (word, category) in cases.items():
        result = parser.parse(text)
        assert result.ok and (word, category) in [(w.word, w.category) for w in result.novel_words], text
        assert all(w.action is None for w in result.novel_words)


def test_unknown_verb_says_which_trained_action_it_maps_to(parser: Parser) -> None:
    from progport.ccg.display import format_result

    assert parser.lexicon.action_constants == {"pack", "push", "put", "move", "align"}
    result = parser.parse("could you grab the red block in the green bowl?")
    assert result.ok and result.program is not None
    [verb] = result.novel_words
    assert (verb.word, verb.action, verb.trained_action) == ("grab", "grab", None)
    assert verb.to_json()["trained_action"] is None
    assert verb.action_note() == "verb 'grab' maps to no trained action constant (action 'grab' is new)"
    assert "action:    verb 'grab' maps to no trained action constant" in format_result(result)
    # before "and put it in Y" an unknown verb is the pick verb of a pick-and-place: a put, and the
    # word is still reported (its sense names no action; the instruction's is the place verb's)
    result = parser.parse("could you grab the red block and put it in the green bowl?")
    assert (
        result.ok
        and result.program == parser.parse("pick up the red block and put it in the green bowl").program
    )
    [verb] = result.novel_words
    assert (verb.word, verb.category, verb.semantics) == ("grab", "(S/PLACE)/NP", "lambda o. lambda k. k(o)")
    assert (verb.action, verb.trained_action) == ("put", "put")
    assert verb.action_note() == "verb 'grab' maps to the trained action constant 'put'"
    assert "action:    verb 'grab' maps to the trained action constant 'put'" in format_result(result)
    # a synonym in the lexicon carries the trained constant itself
    placed = parser.parse("place the red block in the green bowl")
    assert placed.novel_words == () and placed.program is not None
    assert [c.name for c in placed.program.constants()][-1] == "put"


def test_generic_nouns_never_bootstrap() -> None:
    # "object := N : scene()" and "place := verb(put)" are not templates an unknown word can take
    from progport.ccg.bootstrap import BootstrapModel
    from progport.ccg.lexicon import load_lexicon

    templates = {(str(t.category), str(t.template)) for t in BootstrapModel(load_lexicon()).templates}
    assert ("N", "scene()") not in templates
    assert not any("put" in template and "$WORD" not in template for _, template in templates)
    # nor the structural senses of conjunctions (the two-goal "and", "A in B and C in D")
    assert not any(category.startswith("(((GOALS") for category, _ in templates)
    assert any(category == "S/GOALS" for category, _ in templates)  # an unknown verb may take two goals
    assert any(category == "S/GOALS3" for category, _ in templates)  # or three
    pick = ("(S/PLACE)/NP", "lambda o. lambda k. k(o)")
    assert pick in templates  # or be the pick verb of a pick-and-place


def test_paraphrase_set_rates(parser: Parser) -> None:
    cases = paraphrase_set()
    assert len(cases) >= 300 and len({c.text for c in cases}) == len(cases)
    assert {task for c in cases for task in c.tasks} == set(templates())  # all 16 tasks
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
    assert set(rates) == {
        *FAMILIES,
        "sequences",
        "several goals",
        "lists",
        "unseen words",
        "three goals",
        "pick verbs",
    }
    assert all(
        total[family] >= 20 and len({t for c in cases if c.family == family for t in c.tasks}) >= 3
        for family in total
    )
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


@pytest.mark.parametrize("task", sorted(templates()))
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


# content rewrites first, then the frame and the opener before it, then case and punctuation (which
# would hide the words)
_ORDER = ("determiners", "verb synonyms", "location phrases", "politeness", "openers", "case and punctuation")


@settings(max_examples=120, deadline=None, derandomize=True)
@given(
    st.sampled_from(TEMPLATE_SENTENCES),
    st.sets(st.sampled_from(_ORDER), min_size=2),
    st.integers(0, 2**16),
)
def test_composed_rewrites_keep_the_template_program(
    parser: Parser, sentence: TemplateSentence, families: set[str], seed: int
) -> None:
    rng = random.Random(seed)
    text = sentence.text
    for family in _ORDER:
        if family in families:
            text = FAMILIES[family](text, rng) or text
    result = parser.parse(text)
    assert result.ok and result.program == sentence.program, (text, result.failure)


def test_three_clause_sequences_are_one_right_nested_program(parser: Parser) -> None:
    from progport.ccg.programs import right_nested
    from progport.dsl.program import Call

    a, b, c = (s.program for s in TEMPLATE_SENTENCES[:3])
    left = Call("action_concat", (Call("action_concat", (a, b)), c))
    right = Call("action_concat", (a, Call("action_concat", (b, c))))
    assert right_nested(left) == right and right_nested(right) is right and right_nested(a) is a
    text = f"first {TEMPLATE_SENTENCES[0].text}, then {TEMPLATE_SENTENCES[1].text}, then {TEMPLATE_SENTENCES[2].text}"
    result = parser.parse(text, nbest=3)
    assert result.program == right and len(result.readings) == 1 and not result.near_tie


def test_unknown_pick_verbs_are_reported_and_give_put(parser: Parser) -> None:
    from paraphrases import PICK_VERBS

    cases = [c for c in paraphrase_set() if c.family == "pick verbs"]
    assert {w for c in cases for w in c.text.split()} >= set(PICK_VERBS)
    for case in cases:
        result = parser.parse(case.text)
        assert result.ok and result.program == case.program, case.text
        [verb] = [w for w in result.novel_words if w.word in PICK_VERBS]
        assert (verb.category, verb.action, verb.trained_action) == ("(S/PLACE)/NP", "put", "put"), case.text


def test_several_goals_are_one_do_in_sentence_order(parser: Parser) -> None:
    """Two and three goals (with or without the comma before "and") give one ``do``; four do not parse."""
    puts = [s for s in TEMPLATE_SENTENCES if s.task == "put-blocks-in-bowls" and len(s.program.args) == 2]
    goals = [s.program.args[0] for s in puts[:4]]
    rests = [s.text.removeprefix("put ") for s in puts[:4]]
    for text, n in (
        (f"put {rests[0]} and {rests[1]}", 2),
        (f"put {rests[0]}, {rests[1]} and {rests[2]}", 3),
        (f"put {rests[0]}, {rests[1]}, and {rests[2]}", 3),
        (f"put {rests[0]} and {rests[1]} and {rests[2]}", 3),
    ):
        result = parser.parse(text, nbest=3)
        assert result.ok and len(result.readings) == 1, text
        assert result.program == Call("do", (*goals[:n], action("put"))), text
    assert not parser.parse(f"put {rests[0]}, {rests[1]}, {rests[2]} and {rests[3]}").ok
