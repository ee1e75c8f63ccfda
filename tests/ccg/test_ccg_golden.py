"""The canonical examples of issue 2 as golden tests (exact program text)."""

from __future__ import annotations

import pytest

from progport.ccg import Parser, parse_term
from progport.ccg.programs import program_to_term, term_to_program
from progport.ccg.semtypes import SemTypeError
from progport.dsl import DslType, parse_program

BOX = "filter(filter(scene(), box), brown)"
GOLDEN = {
    "pack the flower in the brown box": f"do(goal(filter(scene(), flower), {BOX}, in), pack)",
    "pack the letter R shape in the brown box": (
        f"do(goal(filter(filter(filter(scene(), shape), r), letter), {BOX}, in), pack)"
    ),
    "pack all the blue and red blocks into the brown box": (
        "do(goal(obj_union(filter(filter(scene(), block), blue), filter(filter(scene(), block), red)), "
        f"{BOX}, in), pack)"
    ),
    "pack all the dog statue objects in the brown box": (
        f"do(goal(filter(filter(scene(), statue), dog), {BOX}, in), pack)"
    ),
    "push the pile of red blocks into the green square": (
        "do(goal(filter(filter(scene(), block), red), filter(filter(scene(), square), green), in), push)"
    ),
    "align the rope from front left tip to front right tip": (
        "do(goal(filter(scene(), rope), obj_span(filter(filter(filter(scene(), tip), left), front), "
        "filter(filter(filter(scene(), tip), right), front)), to), align)"
    ),
    "put the red letter A shape in the left letter A shape hole": (
        "do(goal(filter(filter(filter(filter(scene(), shape), a), letter), red), "
        "filter(filter(filter(filter(filter(scene(), hole), shape), a), letter), left), in), put)"
    ),
    "put the yellow blocks in a gray bowl": (
        "do(goal(filter(filter(scene(), block), yellow), filter(filter(scene(), bowl), gray), in), put)"
    ),
    "move the cyan ring to the middle of the stand": (
        "do(goal(filter(filter(scene(), ring), cyan), filter(filter(scene(), stand), middle), to), move)"
    ),
    "move the cyan ring to the lighter brown side": (
        "do(goal(filter(filter(scene(), ring), cyan), filter(filter(filter(scene(), side), brown), lighter), to), move)"
    ),
    "pack the star in the left brown box": f"do(goal(filter(scene(), star), filter({BOX}, left), in), pack)",
    "push the green circle into the left blue square": (
        "do(goal(filter(filter(scene(), circle), green), filter(filter(filter(scene(), square), blue), left), in), push)"
    ),
    "pack the flower in the brown box left of the star": (
        f"do(goal(filter(scene(), flower), relate({BOX}, filter(scene(), star), left), in), pack)"
    ),
    "pack the flower in the brown box left of the star right of the diamond": (
        f"do(goal(filter(scene(), flower), relate({BOX}, relate(filter(scene(), star), "
        "filter(scene(), diamond), right), left), in), pack)"
    ),
    "pack the daxy shape into the box": "do(goal(filter(filter(scene(), shape), daxy), filter(scene(), box), in), pack)",
    "pack the flower in the brown box and then push the red block into the green square": (
        f"action_concat(do(goal(filter(scene(), flower), {BOX}, in), pack), "
        "do(goal(filter(filter(scene(), block), red), filter(filter(scene(), square), green), in), push))"
    ),
}
NOVEL = {
    "move the cyan ring to the middle of the stand": ["ring"],
    "move the cyan ring to the lighter brown side": ["ring"],
    "pack the daxy shape into the box": ["daxy"],
}


@pytest.mark.parametrize("sentence", sorted(GOLDEN))
def test_golden_programs(parser: Parser, sentence: str) -> None:
    result = parser.parse(sentence, nbest=5)
    assert result.ok, result.failure
    assert result.program_text == GOLDEN[sentence]
    assert result.program == parse_program(GOLDEN[sentence])
    assert len(result.readings) == 1  # exactly one program
    assert [w.word for w in result.novel_words] == NOVEL.get(sentence, [])


def test_article_and_letter_a_are_chosen_by_context(parser: Parser) -> None:
    article = parser.parse("put the yellow blocks in a gray bowl").best.derivation
    letter = parser.parse("pack the letter A shape in the brown box").best.derivation
    assert article is not None and letter is not None
    [a1] = [leaf for leaf in article.leaves() if leaf.text == "a"]
    [a2] = [leaf for leaf in letter.leaves() if leaf.text == "a"]
    assert str(a1.category) == "NP/N" and str(a2.category) == "N/N"
    # where syntax allows both, the weights prefer the article
    both = parser.parse("pack a shape in the box", nbest=3)
    assert both.ok and str(both.program).startswith("do(goal(filter(scene(), shape)")


@pytest.mark.parametrize("text", sorted(set(GOLDEN.values())))
def test_meaning_program_round_trip(text: str) -> None:
    program = parse_program(text)
    assert term_to_program(program_to_term(program), expected=DslType.PLAN) == program
    with pytest.raises(SemTypeError, match="has type Plan, expected Object"):
        term_to_program(program_to_term(program), expected=DslType.OBJECT)


def test_non_programs_are_rejected() -> None:
    with pytest.raises(SemTypeError, match="is not an operation call"):
        term_to_program(parse_term("lambda x. filter(x, red)"))
    with pytest.raises(SemTypeError, match="must be Object, got Goal"):
        term_to_program(parse_term("filter(goal(scene(), scene(), in), red)"))
