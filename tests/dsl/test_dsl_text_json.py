"""Printing, reading and JSON round trips of programs, and the reader's error messages."""

from __future__ import annotations

import json

import pytest
from dsl_strategies import plans
from hypothesis import given, settings

from progport.dsl import (
    Call,
    Constant,
    DslSyntaxError,
    DslType,
    ProgramFormatError,
    concept,
    filters,
    format_program,
    parse_program,
    program_from_json,
    program_to_json,
    relation,
    typecheck,
)
from progport.errors import ProgportError

CANONICAL = "do(goal(filter(filter(scene(), block), red), filter(filter(scene(), square), green), in), push)"


def test_canonical_text_reads_to_expected_nodes() -> None:
    program = parse_program(CANONICAL)
    pick = filters("block", "red")
    place = filters("square", "green")
    assert program == Call(
        "do", (Call("goal", (pick, place, relation("in"))), Constant(DslType.ACTION, "push"))
    )
    assert format_program(program) == CANONICAL
    assert typecheck(program) is DslType.PLAN


def test_constants_are_typed_by_their_slot() -> None:
    program = parse_program("do(goal(scene(), relate(scene(), scene(), left), to), move)")
    kinds = [(c.name, c.type) for c in program.constants()]
    assert kinds == [("left", DslType.OBJ_REL), ("to", DslType.OBJ_REL), ("move", DslType.ACTION)]


def test_program_nodes_are_hashable_and_immutable() -> None:
    a, b = parse_program(CANONICAL), parse_program(CANONICAL)
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    with pytest.raises(AttributeError):
        a.op = "goal"  # type: ignore[misc]


@settings(max_examples=150, deadline=None)
@given(plans)
def test_text_round_trip_is_identity(program: Call) -> None:
    text = format_program(program)
    assert parse_program(text) == program
    assert format_program(parse_program(text)) == text


@settings(max_examples=150, deadline=None)
@given(plans)
def test_json_round_trip_is_identity(program: Call) -> None:
    data = program_to_json(program)
    assert program_from_json(json.loads(json.dumps(data))) == program


def test_json_node_format() -> None:
    data = program_to_json(parse_program(CANONICAL))
    assert data["op"] == "do"
    goal = data["args"][0]
    assert goal["args"][2] == {"relation": "in"}
    assert data["args"][1] == {"action": "push"}
    assert goal["args"][0] == {
        "op": "filter",
        "args": [
            {"op": "filter", "args": [{"op": "scene", "args": []}, {"concept": "block"}]},
            {"concept": "red"},
        ],
    }


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "1:1: unexpected end of input"),
        ("do(goal(scene(), scene(), in), push", "1:36: unexpected end of input"),
        ("filtr(scene(), red)", "unknown DSL operation 'filtr'; did you mean 'filter'?"),
        ("filter(red, scene())", "1:8: argument 1 of filter must be an Object expression"),
        ("do(push)", "do takes (Goal+, Action) but got 1 argument(s)"),
        ("filter(scene() red)", "1:16: unexpected name 'red', expected ')', ','"),
        ("filter(scene(), $)", "1:17: unexpected character '$'"),
    ],
)
def test_reader_errors_have_position_and_caret(text: str, fragment: str) -> None:
    with pytest.raises(DslSyntaxError) as info:
        parse_program(text)
    message = str(info.value)
    assert fragment in message
    assert "^" in message  # caret line
    assert "__ANON" not in message
    assert isinstance(info.value, ProgportError)


def test_quoted_constant_names_round_trip() -> None:
    program = Call("filter", (Call("scene"), concept('red "box", 2')))
    text = format_program(program)
    assert text == 'filter(scene(), "red \\"box\\", 2")'
    assert parse_program(text) == program


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        ([], "$: expected an object"),
        ({"op": "filtr", "args": []}, "$.op: unknown DSL operation 'filtr'"),
        ({"op": "do", "args": {}}, "$.args: expected a list"),
        ({"op": "do", "args": [{"colour": "red"}]}, "$.args[0]: unknown key 'colour'"),
        ({"op": "do", "args": [{"concept": ""}]}, "$.args[0].concept: expected a non-empty string"),
        ({"op": "do", "args": [], "x": 1}, "unexpected key(s) ['x']"),
        ({"concept": "red"}, "a program must be an operation node"),
    ],
)
def test_json_errors_name_the_path(data: object, fragment: str) -> None:
    with pytest.raises(ProgramFormatError) as info:
        program_from_json(data)
    assert fragment in str(info.value)
