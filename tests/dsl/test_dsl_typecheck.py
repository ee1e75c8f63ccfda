"""Type checker: signatures of Table 4, arity and argument errors naming the offending node."""

from __future__ import annotations

import pytest
from dsl_strategies import objects, plans
from hypothesis import given, settings

from progport.dsl import (
    SIGNATURES,
    Call,
    Constant,
    DslType,
    DslTypeError,
    action,
    concept,
    relation,
    typecheck,
)
from progport.dsl.program import filters, scene


def test_signatures_are_table_4_and_obj_span() -> None:
    rendered = {name: str(sig) for name, sig in SIGNATURES.items()}
    assert rendered == {
        "scene": "scene() -> Object",
        "filter": "filter(Object, ObjProp) -> Object",
        "relate": "relate(Object, Object, ObjRel) -> Object",
        "goal": "goal(Object, Object, ObjRel) -> Goal",
        "do": "do(Goal+, Action) -> Plan",
        "obj_union": "obj_union(Object, Object) -> Object",
        "obj_span": "obj_span(Object, Object) -> Object",
        "action_concat": "action_concat(Plan, Plan) -> Plan",
    }


@settings(max_examples=100, deadline=None)
@given(plans)
def test_generated_plans_typecheck(program: Call) -> None:
    assert typecheck(program) is DslType.PLAN


@settings(max_examples=50, deadline=None)
@given(objects)
def test_object_programs_need_object_expectation(program: Call) -> None:
    assert typecheck(program, expected=DslType.OBJECT) is DslType.OBJECT
    with pytest.raises(DslTypeError, match="has type Object, expected Plan"):
        typecheck(program)


def _goal(place: Call | Constant) -> Call:
    return Call("goal", (filters("block"), place, relation("in")))


@pytest.mark.parametrize(
    ("program", "path", "fragment"),
    [
        (
            Call("do", (_goal(concept("box")), action("pack"))),
            "do.0 > goal.1",
            "argument 2 of goal must be Object",
        ),
        (Call("do", (action("pack"),)), "do", "do takes (Goal+, Action) but got 1"),
        (
            Call("do", (_goal(scene()), concept("pack"))),
            "do.1",
            "argument 2 of do must be Action, got ObjProp",
        ),
        (
            Call("do", (_goal(Call("filter", (scene(),))), action("pack"))),
            "do.0 > goal.1 > filter",
            "filter takes (Object, ObjProp) but got 1",
        ),
        (
            Call("do", (_goal(Call("filtr", ())), action("pack"))),
            "do.0 > goal.1 > filtr",
            "did you mean 'filter'",
        ),
        (
            Call("action_concat", (Call("do", (_goal(scene()), action("pack"))), scene())),
            "action_concat.1",
            "Plan",
        ),
    ],
)
def test_type_errors_name_the_node(program: Call, path: str, fragment: str) -> None:
    with pytest.raises(DslTypeError) as info:
        typecheck(program)
    assert info.value.path == path
    assert fragment in str(info.value)
    assert path in str(info.value)


def test_do_accepts_several_goals() -> None:
    program = Call("do", (_goal(scene()), _goal(filters("bowl")), action("put")))
    assert typecheck(program) is DslType.PLAN


def test_constant_types_are_restricted() -> None:
    with pytest.raises(ValueError, match="cannot have type Object"):
        Constant(DslType.OBJECT, "box")
