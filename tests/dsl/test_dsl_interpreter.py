"""The interpreter skeleton with a symbolic, set-based op table (the way issue 4 plugs in masks)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from progport.dsl import Call, Interpreter, OpTable, parse_program
from progport.errors import ConfigError, UnknownNameError


@dataclass(frozen=True)
class Thing:
    name: str
    words: frozenset[str]
    x: float


@dataclass(frozen=True)
class Scene:
    things: tuple[Thing, ...]


def _relate(ctx: Scene, target: frozenset[Thing], ref: frozenset[Thing], rel: str) -> frozenset[Thing]:
    sides = {"left": lambda t, r: t.x < r.x, "right": lambda t, r: t.x > r.x}
    return frozenset(t for t in target if any(sides[rel](t, r) for r in ref))


SYMBOLIC = OpTable(
    {
        "scene": lambda ctx: frozenset(ctx.things),
        "filter": lambda ctx, objs, word: frozenset(t for t in objs if word in t.words),
        "relate": _relate,
        "obj_union": lambda ctx, a, b: a | b,
        "goal": lambda ctx, pick, place, rel: (
            tuple(sorted(t.name for t in pick)),
            tuple(sorted(t.name for t in place)),
            rel,
        ),
        "do": lambda ctx, *args: (args[-1], args[:-1]),
        "action_concat": lambda ctx, a, b: (a, b),
    }
)
SCENE = Scene(
    (
        Thing("b1", frozenset({"red", "block"}), 0.1),
        Thing("b2", frozenset({"blue", "block"}), 0.2),
        Thing("box_l", frozenset({"brown", "box"}), 0.3),
        Thing("star", frozenset({"star"}), 0.5),
        Thing("box_r", frozenset({"brown", "box"}), 0.7),
    )
)


def test_runs_program_and_traces_every_call() -> None:
    program = parse_program(
        "do(goal(obj_union(filter(filter(scene(), block), red), filter(filter(scene(), block), blue)), "
        "relate(filter(filter(scene(), box), brown), filter(scene(), star), right), in), pack)"
    )
    run = Interpreter(SYMBOLIC).run(program, SCENE)
    assert run.value == ("pack", ((("b1", "b2"), ("box_r",), "in"),))
    assert len(run.trace) == sum(1 for _ in program.walk())
    assert [e.node.op for e in run.trace][-1] == "do"
    goal = program.args[0]
    assert isinstance(goal, Call) and isinstance(goal.args[1], Call)
    relate = goal.args[1]
    assert {t.name for t in run.trace.value(relate)} == {"box_r"}
    assert {t.name for t in run.trace.at("do.0 > goal.1 > relate")} == {"box_r"}
    assert len(run.trace.by_op("filter")) == 7


def test_do_receives_all_goals() -> None:
    program = parse_program("do(goal(scene(), scene(), in), goal(filter(scene(), star), scene(), to), put)")
    value = Interpreter(SYMBOLIC).run(program, SCENE).value
    assert value[0] == "put" and len(value[1]) == 2


def test_tables_are_extended_without_touching_the_core() -> None:
    calls: list[str] = []

    def counting_filter(ctx: Scene, objs: frozenset[Thing], word: str) -> frozenset[Thing]:
        calls.append(word)
        return frozenset(t for t in objs if word in t.words)

    table = SYMBOLIC.extended({"filter": counting_filter})
    Interpreter(table).run(
        parse_program("do(goal(filter(scene(), star), filter(scene(), box), in), pack)"), SCENE
    )
    assert calls == ["star", "box"]
    assert "filter" in SYMBOLIC and SYMBOLIC.get("filter") is not counting_filter


def test_register_decorator_and_missing_implementations() -> None:
    table = OpTable()

    @table.register("scene")
    def _scene(ctx: Scene) -> frozenset[Thing]:
        return frozenset(ctx.things)

    with pytest.raises(ConfigError, match=r"do, filter, goal with no implementation \(implemented: scene\)"):
        Interpreter(table).run(parse_program("do(goal(filter(scene(), star), scene(), in), pack)"), SCENE)
    with pytest.raises(UnknownNameError, match="unknown DSL operation 'fliter'"):
        table.add("fliter", _scene)
