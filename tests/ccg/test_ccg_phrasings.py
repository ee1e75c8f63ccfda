"""Issue 27's first phrasings: "on" a container, multi-word spatial phrases, noun synonyms, colour
compounds, and a learned lexicon given to ``--lexicon`` (exact programs; properties over the
benchmark's words; the CLI as a subprocess)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from progport.ccg import Parser, lexicon_from_text
from progport.ccg.lexicon import default_lexicon_path
from progport.core import vocabulary
from progport.dsl.program import Call, action, filters, relation
from progport.testing.templates import noun_phrase

COLORS = st.sampled_from(vocabulary.TRAIN_COLORS)
CONTAINERS = st.sampled_from(("bowl", "box", "square"))
# one-word train shapes (the letters are "letter X shape", whose relative phrases need their own tests)
SHAPES = st.sampled_from([s for s in vocabulary.TRAIN_SHAPES if " " not in s])
VERBS = {"put": "put", "place": "put", "move": "move", "pack": "pack", "push": "push"}
GOAL_PHRASES = {
    "to the left of": "left",
    "on the left of": "left",
    "left of": "left",
    "to the right of": "right",
    "on the right of": "right",
    "right of": "right",
    "in front of": "front",
    "behind": "back",
    "in back of": "back",
}
RELATIVE_PHRASES = {
    "left of": "left",
    "to the left of": "left",
    "on the left of": "left",
    "right of": "right",
    "to the right of": "right",
    "in front of": "front",
    "behind": "back",
    "in back of": "back",
}
BOX = filters("box", "brown")


def _do(verb: str, pick: Call, place: Call, rel: str) -> Call:
    return Call("do", (Call("goal", (pick, place, relation(rel))), action(verb)))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(COLORS, COLORS, CONTAINERS, st.sampled_from(("on", "onto", "on top of", "inside", "inside of")))
def test_on_a_container_is_in_it(parser: Parser, pick: str, place: str, container: str, prep: str) -> None:
    on = parser.parse(f"put the {pick} blocks {prep} the {place} {container}")
    inside = parser.parse(f"put the {pick} blocks in the {place} {container}")
    assert on.ok and on.program == inside.program == _do("put", filters("block", pick), filters(container, place), "in")
    assert on.novel_words == ()


def test_on_a_bowl_is_the_put_blocks_in_bowls_program(parser: Parser) -> None:
    """The issue's sentence gives exactly the program of the task's own template sentence."""
    on = parser.parse("put the red block on the green bowl", nbest=3)
    template = parser.parse("put the red blocks in a green bowl")
    assert on.program_text == (
        "do(goal(filter(filter(scene(), block), red), filter(filter(scene(), bowl), green), in), put)"
    )
    assert on.program == template.program and len(on.readings) == 1


@settings(max_examples=80, deadline=None, derandomize=True)
@given(st.sampled_from(sorted(VERBS)), COLORS, COLORS, CONTAINERS, st.sampled_from(sorted(GOAL_PHRASES)))
def test_spatial_goal_phrases_name_the_relation(
    parser: Parser, verb: str, pick: str, place: str, container: str, phrase: str
) -> None:
    result = parser.parse(f"{verb} the {pick} block {phrase} the {place} {container}", nbest=3)
    expected = _do(VERBS[verb], filters("block", pick), filters(container, place), GOAL_PHRASES[phrase])
    assert result.ok and result.program == expected and len(result.readings) == 1, result.failure


@settings(max_examples=60, deadline=None, derandomize=True)
@given(SHAPES, SHAPES, st.sampled_from(sorted(RELATIVE_PHRASES)))
def test_spatial_relative_phrases_relate_the_box(parser: Parser, shape: str, ref: str, phrase: str) -> None:
    result = parser.parse(f"pack the {shape} in the brown box {phrase} the {ref}", nbest=3)
    place = Call("relate", (BOX, noun_phrase(ref), relation(RELATIVE_PHRASES[phrase])))
    assert result.ok and result.program == _do("pack", noun_phrase(shape), place, "in"), result.failure
    assert len(result.readings) == 1


def test_the_issue_left_of_sentence(parser: Parser) -> None:
    result = parser.parse("put the red block to the left of the green bowl")
    assert result.program_text == (
        "do(goal(filter(filter(scene(), block), red), filter(filter(scene(), bowl), green), left), put)"
    )


SYNONYMS = {  # (a sentence with the synonym, the same with the benchmark's word)
    "cube": ("put the red cube in the green bowl", "put the red block in the green bowl"),
    "cubes": ("pack all the blue cubes into the brown box", "pack all the blue blocks into the brown box"),
    "grey": ("put the grey block in the grey bowl", "put the gray block in the gray bowl"),
    "zone": ("push the pile of red blocks into the green zone", "push the pile of red blocks into the green square"),
    "figurine": ("pack the rhino figurine in the brown box", "pack the rhino figure in the brown box"),
    "frying pan": ("pack the frying pan in the brown box", "pack the frypan in the brown box"),
}


@pytest.mark.parametrize("word", sorted(SYNONYMS))
def test_noun_synonyms_are_the_benchmark_words(parser: Parser, word: str) -> None:
    said, canonical = SYNONYMS[word]
    result = parser.parse(said)
    assert result.ok and result.novel_words == ()  # known, not bootstrapped as a new noun
    assert result.program == parser.parse(canonical).program
    assert not set(word.split()) & vocabulary.test_only_words()


def test_colour_compounds_share_the_noun_like_the_household_names(parser: Parser) -> None:
    """ "the black and white sneaker" is ONE object with both colours (issue 27 item 17d; it was the
    union of black sneakers and white sneakers): the colours apply in a chain, as stacked modifiers
    do ("the black white sneaker"), as in the train object "red and black flashlight"
    (the benchmark's convention, noun_phrase)."""
    sneaker = parser.parse("pack the black and white sneaker in the brown box", nbest=3)
    flashlight = parser.parse("pack the red and black flashlight in the brown box", nbest=3)
    chain = filters("sneaker", "white", "black")
    assert noun_phrase("black and white sneaker") == chain
    assert flashlight.program == _do("pack", noun_phrase("red and black flashlight"), BOX, "in")
    assert flashlight.program == _do("pack", filters("flashlight", "black", "red"), BOX, "in")
    assert sneaker.ok and len(sneaker.readings) == 1
    assert sneaker.program == _do("pack", chain, BOX, "in")
    assert sneaker.program == parser.parse("pack the black white sneaker in the brown box").program
    towel = parser.parse("pack the green and yellow striped towel in the brown box", nbest=3)
    assert towel.ok and len(towel.readings) == 1
    assert towel.program == _do("pack", filters("towel", "striped", "yellow", "green"), BOX, "in")


def test_colour_compounds_before_a_plural_noun_are_the_union(parser: Parser) -> None:
    """ "the black and white sneakers" keeps the distributive reading (black ones and white ones):
    the number of the head noun, read off its surface form, decides (issue 27 item 17d)."""
    sneakers = parser.parse("pack the black and white sneakers in the brown box", nbest=3)
    union = Call("obj_union", (filters("sneaker", "black"), filters("sneaker", "white")))
    assert sneakers.ok and len(sneakers.readings) == 1
    assert sneakers.program == _do("pack", union, BOX, "in")
    assert noun_phrase("black and white sneaker", plural=True) == union
    blocks = parser.parse("pack all the red and blue blocks into the brown box", nbest=3)
    assert blocks.ok and len(blocks.readings) == 1
    assert blocks.program == _do("pack", noun_phrase("red and blue block", plural=True), BOX, "in")


def test_coordinated_noun_phrases_stay_two_objects(parser: Parser) -> None:
    """ "the red block and white sneaker" coordinates two nominals, each with its own colour: every
    reading is a union of blocks and sneakers, never one object, and the intended bracketing is one
    of them (issue 27 item 17d)."""
    result = parser.parse("pack the red block and white sneaker in the brown box", nbest=5)
    two = Call("obj_union", (filters("block", "red"), filters("sneaker", "white")))
    assert result.ok
    programs = [reading.program for reading in result.readings]
    assert _do("pack", two, BOX, "in") in programs
    for program in programs:
        assert "obj_union(" in str(program), program


def test_a_lexicon_without_number_keeps_the_union() -> None:
    """Number is the lexicon's to declare (``category N[num]``): without it nothing is numbered,
    the rule intersection never applies and coordinated modifiers are the union, as before."""
    text = default_lexicon_path().read_text(encoding="utf-8")
    plain = (
        text.replace("category N[num] : Object", "category N : Object")
        .replace("N[sg]", "N")
        .replace("N[pl]", "N")
    )
    parser = Parser(lexicon_from_text(plain, "plain.lex"))
    assert not parser.lexicon.numbered
    result = parser.parse("pack the black and white sneaker in the brown box", nbest=3)
    union = Call("obj_union", (filters("sneaker", "black"), filters("sneaker", "white")))
    assert result.ok and result.program == _do("pack", union, BOX, "in")


@pytest.mark.xfail(strict=True, reason="known: a near tie with 'red' over both nominals (equal scores)")
def test_coordinated_noun_phrases_prefer_their_own_modifiers(parser: Parser) -> None:
    """The intended bracketing of "the red block and white sneaker" should win clearly over "red"
    distributed over "block and white sneaker"; both use the same senses, so today they tie."""
    result = parser.parse("pack the red block and white sneaker in the brown box", nbest=3)
    two = Call("obj_union", (filters("block", "red"), filters("sneaker", "white")))
    assert result.program == _do("pack", two, BOX, "in") and not result.near_tie


@pytest.mark.parametrize(
    ("phrase", "expected"),
    [
        ("the box that is black and white", filters("box", "white", "black")),
        (
            "the boxes that are black and white",
            Call("obj_union", (filters("box", "black"), filters("box", "white"))),
        ),
        ("the black, white and red sneaker", filters("sneaker", "red", "white", "black")),
        ("the black and white side of the stand", filters("stand", "side", "white", "black")),
        (
            "the box on the left and right",
            Call("obj_union", (filters("box", "left"), filters("box", "right"))),
        ),
    ],
)
def test_colour_compounds_agree_in_number(parser: Parser, phrase: str, expected: Call) -> None:
    """A predicate after "is" holds of one object, after "are" of each (a relative clause's verb
    agrees like the head noun); a comma list of colours before a singular noun is one chain too;
    "side of" and "middle of" name one part; places after "on the" are rival properties, so
    coordinated they are distributive. None of these is a near tie."""
    result = parser.parse(f"pack {phrase} in the brown box", nbest=3)
    assert result.ok and result.program == _do("pack", expected, BOX, "in"), result.failure
    assert not result.near_tie


def _parse_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", "parse", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        cwd=cwd,
    )


def test_a_learned_lexicon_given_as_lexicon_says_to_use_learn(tmp_path: Path) -> None:
    made = _parse_cli("pack the daxy block in the brown box", "--learn", "me.json", cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    for extra in ((), ("--learn", "other.json")):
        proc = _parse_cli("pack the daxy block in the brown box", "--lexicon", "me.json", *extra, cwd=tmp_path)
        assert proc.returncode == 2 and proc.stdout == ""
        assert proc.stderr.splitlines() == [
            "error: me.json is a learned lexicon (the words 'progport parse --learn' keeps), "
            "not a .lex lexicon: load it with --learn me.json"
        ]
    assert not (tmp_path / "other.json").exists()


@pytest.mark.parametrize("text", ['{"a": 1}\n', "[1, 2]", "\ufeff  {}", "[" * 50_000 + "]" * 50_000])
def test_any_json_given_as_lexicon_is_one_error_line(tmp_path: Path, text: str) -> None:
    (tmp_path / "x.json").write_text(text, encoding="utf-8")
    proc = _parse_cli("pack the flower in the brown box", "--lexicon", "x.json", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr
    assert proc.stderr.splitlines() == [
        "error: x.json is JSON, not a .lex lexicon file (docs/lexicon.md describes the format)"
    ]
