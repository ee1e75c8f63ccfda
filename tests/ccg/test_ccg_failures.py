"""Structured parse failures, and garbage input that never raises and stays under a second."""

from __future__ import annotations

import itertools

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from progport.ccg import Parser, ParserConfig, ParseResult
from progport.testing.timing import cpu_seconds


def _assert_well_formed_failure(result: ParseResult) -> None:
    assert not result.ok and result.failure is not None
    assert result.failure.message
    fragments = result.failure.fragments
    if result.tokens:
        # the fragments cover every token exactly once, left to right
        assert fragments[0].start == 0 and fragments[-1].end == len(result.tokens)
        assert all(a.end == b.start for a, b in itertools.pairwise(fragments))
    for unknown in result.failure.unknown_words:
        assert result.tokens[unknown.position] == unknown.word


def test_unknown_word_with_close_match(parser: Parser) -> None:
    result = parser.parse("pack the flower in the brwn bxo !!", nbest=1)
    # two unknown words are bootstrapped first; "brwn bxo" can be adjective + noun, so this parses
    assert result.ok and [w.word for w in result.novel_words] == ["brwn", "bxo"]
    failed = Parser(config=ParserConfig(bootstrap=False)).parse("pack the flowr in the box")
    assert failed.failure is not None
    [unknown] = failed.failure.unknown_words
    assert unknown.word == "flowr" and unknown.position == 2 and "flower" in unknown.close_matches
    assert "did you mean 'flower'" in failed.failure.message
    _assert_well_formed_failure(failed)


def test_fragments_and_first_failed_combination(parser: Parser) -> None:
    result = parser.parse("pack the flower in the blue")
    _assert_well_formed_failure(result)
    failure = result.failure
    assert failure is not None
    assert [(f.text, f.categories[0]) for f in failure.fragments] == [
        ("pack the flower", "S/PP"),
        ("in", "PP/NP"),
        ("the", "NP/N"),
        ("blue", "N/N"),
    ]
    combo = failure.failed_combination
    assert combo is not None and combo.left.text == "pack the flower" and combo.right.text == "in"
    assert (
        "forward application needs 'pack the flower' (S/PP) to be followed by PP, not PP/NP" in combo.reason
    )
    assert result.to_json()["error"]["failed_combination"]["reason"] == combo.reason


def test_whole_text_of_the_wrong_category(parser: Parser) -> None:
    result = parser.parse("the red block")
    _assert_well_formed_failure(result)
    assert result.failure is not None
    assert (
        "parses only as NP" in result.failure.message
        and "not as an instruction (S)" in result.failure.message
    )
    assert result.failure.failed_combination is None


def test_word_known_only_inside_a_phrase() -> None:
    failed = Parser(config=ParserConfig(bootstrap=False)).parse("push the pile")
    assert failed.failure is not None
    assert failed.failure.unknown_words[0].in_phrases == ("pile of",)
    assert "'pile' (only in 'pile of')" in failed.failure.message


GARBAGE = [
    "",
    "   ",
    "?!... ,,, ;;",
    " ".join(f"w{i}" for i in range(500)),
    " ".join(["pack", "the", "red", "block", "into", "the", "box"] * 72),
    " ".join(["the"] * 60),
    " ".join(["and"] * 59),
    " ".join(["red"] * 59 + ["block"]),
    "упакуй 红色 方块 🤖 café naïve",
    "\x00\x01\x02 pack \ufeff the\u200b box",
    "pack the " + "a" * 10_000 + " in the box",
    "a a a a a a a a a a a a a a a a a a a a a a a a",
]


@pytest.mark.parametrize("text", GARBAGE, ids=range(len(GARBAGE)))
def test_garbage_never_raises_and_is_fast(parser: Parser, text: str) -> None:
    result, elapsed = cpu_seconds(lambda: parser.parse(text))  # the parser's work, not the machine's load
    assert elapsed < 1.0, elapsed
    if not result.ok:
        _assert_well_formed_failure(result)
    result.to_json()


@settings(max_examples=150, deadline=None)
@given(
    st.one_of(
        st.text(max_size=200),
        st.lists(
            st.one_of(
                st.sampled_from(
                    ["pack", "the", "red", "and", "then", "box", "in", "of", "left", "a", "to", "all"]
                ),
                st.text(min_size=1, max_size=8),
            ),
            max_size=40,
        ).map(" ".join),
    )
)
def test_fuzzed_input_never_raises(text: str) -> None:
    parser = _parser()
    result, seconds = cpu_seconds(lambda: parser.parse(text, nbest=2))
    assert seconds < 1.0
    if result.ok:
        assert result.program is not None
    else:
        _assert_well_formed_failure(result)
    result.to_json(explain=True)


_PARSERS: list[Parser] = []


def _parser() -> Parser:
    if not _PARSERS:
        _PARSERS.append(Parser())
    return _PARSERS[0]


def test_failure_blames_what_failed_not_a_bootstrapped_word(parser: Parser) -> None:
    # 'hexagon' and 'far' bootstrap into senses that fit their neighbours; the break is the PP
    result = parser.parse("pack the blue hexagon in the box to the far left of the star")
    _assert_well_formed_failure(result)
    assert result.failure is not None
    message = result.failure.message
    assert "no sense of the unknown word" not in message
    assert "first failure: neither 'pack the blue hexagon in the box' (S) nor" in message
    assert "bootstrapped to fit: 'hexagon' (in 'pack the blue hexagon in the box')" in message
    # a word that fits nothing is still named
    result = Parser().parse("pack the box the")
    assert (
        result.failure is not None
        and "first failure: forward application needs 'pack the box' (S/PP)" in result.failure.message
    )


@pytest.mark.parametrize("text", ["red block", "red blocks"])
def test_failures_show_categories_without_the_number(parser: Parser, text: str) -> None:
    """A noun's number (``N[sg]``, ``N[pl]``, issue 27 item 17d) is the parser's bookkeeping: the
    fragments and messages a failure reports name ``N`` as they did before it (scripts read them)."""
    result = parser.parse(text)
    assert result.failure is not None and result.failure.fragments[0].categories == ("N",)
    assert "parses only as N," in result.failure.message
