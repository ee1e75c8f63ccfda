"""The CKY chart agrees with brute-force enumeration of all bracketings (right-branching included)."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterator

from hypothesis import given, settings
from hypothesis import strategies as st

from progport.ccg import Parser, ParserConfig
from progport.ccg.categories import Category
from progport.ccg.chart import MAX_CATEGORY_CHARS
from progport.ccg.semantics import Term

VOCAB = [
    "pack", "the", "red", "blue", "and", "block", "box", "in", "into", "left", "right", "of", "star", "all",
    "a", "letter", "shape", "hole", "to", "from", "tip", "front", "middle", "stand", "then", "pile", "object",
    "dax",
]  # fmt: skip

Derivation = tuple[Category, Term, float]


def _all_derivations(
    parser: Parser, words: tuple[str, ...], plural: tuple[bool, ...] | None = None
) -> dict[tuple[int, int], list[Derivation]]:
    """Every derivation of every span as an explicit list, by recursion over all split points.

    Nothing is packed or merged: each derivation is listed once per way of building it, so counts
    and best scores come out of plain enumeration (span lists are memoised, their contents are not).
    A noun's sense has the number of its (last) word, ``plural`` (default: singular), as in the chart.
    """
    n = len(words)
    many = plural or (False,) * n
    lexical: dict[tuple[int, int], list[Derivation]] = defaultdict(list)
    for start, end, sense in parser.lexical_senses(words):
        category = parser.number(sense.category, many[end - 1])
        lexical[(start, end)].append((category, sense.semantics, sense.log_weight))
    grammar = parser.matcher.grammar

    memo: dict[tuple[int, int], list[Derivation]] = {}

    def derive(i: int, j: int) -> list[Derivation]:
        if (i, j) not in memo:
            memo[(i, j)] = list(_derive(i, j))
        return memo[(i, j)]

    def _derive(i: int, j: int) -> Iterator[Derivation]:
        yield from lexical.get((i, j), [])
        for k in range(i + 1, j):
            for lc, lm, ls in derive(i, k):
                for rc, rm, rs in derive(k, j):
                    for rule in parser.rules:
                        match = rule.match(lc, rc, grammar, j == n)
                        # the chart's documented cap on category size (chart.MAX_CATEGORY_CHARS)
                        if match is not None and len(str(match.result)) <= MAX_CATEGORY_CHARS:
                            meaning = match.meaning(lm, rm)
                            if meaning is not None:
                                yield (match.result, meaning, ls + rs)

    return {(i, j): derive(i, j) for i in range(n) for j in range(i + 1, n + 1)}


def _summaries(derivations: list[Derivation]) -> dict[tuple[Category, Term], tuple[int, float]]:
    out: dict[tuple[Category, Term], tuple[int, float]] = {}
    for cat, meaning, score in derivations:
        count, best = out.get((cat, meaning), (0, -math.inf))
        out[(cat, meaning)] = (count + 1, max(best, score))
    return out


def _check(parser: Parser, words: tuple[str, ...], plural: tuple[bool, ...] | None = None) -> None:
    chart = parser.chart(words, plural=plural)
    for span, derivations in _all_derivations(parser, words, plural).items():
        expected = _summaries(derivations)
        cell = chart.cell(*span)
        got = {key: (item.count, item.score) for key, item in cell.items()}
        assert set(got) == set(expected), (words, span)
        for key, (count, best) in expected.items():
            assert got[key][0] == count, (words, span, key)
            assert math.isclose(got[key][1], best), (words, span, key)


@settings(max_examples=150, deadline=None, derandomize=True)  # the same 150 examples on every CI run
@given(st.lists(st.sampled_from(VOCAB), min_size=1, max_size=7))
def test_chart_equals_brute_force(words: list[str]) -> None:
    _check(_parser(), tuple(words))


def test_chart_equals_brute_force_on_stacked_coordination() -> None:
    """Found by the randomised property test: here the category cap is what tells the two apart."""
    _check(_parser(), ("and", "and", "and", "and", "pile"))


def test_chart_equals_brute_force_on_right_branching_phrases(parser: Parser) -> None:
    for text in [
        "box left of the star",
        "the star right of the box",
        "box left of the star right of the box",
        "red and blue block",
        "front left tip to front tip",
        "pack the box into the box",
        "all the pile of red block",
    ]:
        _check(parser, tuple(text.split()))


def test_chart_equals_brute_force_with_plural_nouns(parser: Parser) -> None:
    """Singular and plural heads ("red and blue block(s)", issue 27 item 17d) read differently;
    the chart agrees with enumeration either way."""
    for text, plural in [
        ("red and blue block", (False, False, False, True)),
        ("pack the red and blue block into the box", (False,) * 5 + (True,) + (False,) * 3),
        ("the red block and blue box", (False, False, True, False, False, True)),
    ]:
        _check(parser, tuple(text.split()), plural)


def test_right_branching_derivation_is_found(parser: Parser) -> None:
    # the reference of "left of" is itself modified: only right-branching gives this program
    words = tuple(["box", "left", "of", "the", "star", "right", "of", "the", "box"])
    chart = parser.chart(words, bootstrap=False)
    meanings = {str(m) for (c, m) in chart.cell(0, len(words)) if str(c) == "NR"}
    assert meanings == {
        "relate(filter(scene(), box), relate(filter(scene(), star), filter(scene(), box), right), left)"
    }


def test_syntax_pruning_keeps_every_complete_reading(parser: Parser) -> None:
    for text in [
        "pack the red and blue block into the left box",
        "push all the pile of red block into the square",
    ]:
        words = tuple(text.split())
        full = {k: v.count for k, v in parser.chart(words).cell(0, len(words)).items() if str(k[0]) == "S"}
        pruned = {k: v.count for k, v in parser.chart(words, prune=True).cell(0, len(words)).items()}
        assert pruned == full and full


def test_packing_counts_spurious_derivations(parser: Parser) -> None:
    result = parser.parse("pack all the dog statue objects in the brown box")
    assert result.ok and len(result.readings) == 1
    assert result.best.derivations > 1  # "all" and "objects" vanish in several orders, one packed item


_PARSERS: list[Parser] = []


def _parser() -> Parser:
    if not _PARSERS:
        _PARSERS.append(Parser())
    return _PARSERS[0]


def test_cell_beam_keeps_the_best_items(parser: Parser) -> None:
    sentence = "put the white razer mouse in the brown box"
    narrow = Parser(parser.lexicon, ParserConfig(max_cell_items=3, prune_with_syntax=False))
    result = narrow.parse(sentence)
    assert result.ok and result.program == parser.parse(sentence).program
    chart = narrow.chart(tuple(sentence.split()))
    assert chart.pruned
    assert all(len(chart.items(s, e)) <= 3 for s in range(chart.n) for e in range(s + 1, chart.n + 1))


def test_exhausted_work_budget_gives_a_structured_failure(parser: Parser) -> None:
    hurried = Parser(parser.lexicon, ParserConfig(max_chart_items=1))
    result = hurried.parse("pack the flower in the brown box left of the star right of the diamond")
    assert not result.ok and result.failure is not None
    assert result.failure.message == (
        "parse abandoned: work budget of 1 chart items exhausted (too many combinations)"
    )
    assert result.failure.fragments[0].start == 0
    assert result.failure.fragments[-1].end == len(result.tokens)
