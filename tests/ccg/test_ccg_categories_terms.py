"""Round trips of categories and terms, beta normalisation, capture-free substitution, type inference."""

from __future__ import annotations

import re

import pytest
from ccg_strategies import categories, closed_terms
from hypothesis import given, settings

from progport.ccg import format_category, format_term, parse_category, parse_term
from progport.ccg.categories import AtomicCategory, Category, Functor, bare, unifies, with_feature
from progport.ccg.semantics import (
    App,
    Const,
    Lam,
    Op,
    Term,
    Var,
    apply,
    is_normal,
    normalize,
    rename_constant,
)
from progport.ccg.semtypes import Arrow, SemType, SemTypeError, TypeVar, check_type, infer_type
from progport.ccg.syntax import CcgSyntaxError
from progport.dsl.types import DslType

S, NP, N = AtomicCategory("S"), AtomicCategory("NP"), AtomicCategory("N")


@settings(max_examples=200, deadline=None)
@given(categories)
def test_category_round_trip(cat: Category) -> None:
    assert parse_category(format_category(cat)) == cat
    assert hash(parse_category(format_category(cat))) == hash(cat)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("S/(S/NP)", Functor(S, "/", Functor(S, "/", NP))),
        ("(S/PP)/NP", Functor(Functor(S, "/", AtomicCategory("PP")), "/", NP)),
        ("S/PP/NP", Functor(Functor(S, "/", AtomicCategory("PP")), "/", NP)),  # slashes associate left
        ("(N\\N)/NP", Functor(Functor(N, "\\", N), "/", NP)),
    ],
)
def test_category_reading_and_printing(text: str, expected: Category) -> None:
    assert parse_category(text) == expected
    assert parse_category(str(expected)) == expected
    if text != "S/PP/NP":
        assert str(expected) == text


def test_features_read_print_and_unify() -> None:
    """``N[sg]``/``N[pl]``: the number of a nominal (issue 27 item 17d); a category without the
    feature unifies with either value, two different values never do."""
    sg, pl = AtomicCategory("N", "sg"), AtomicCategory("N", "pl")
    half = parse_category("N[pl]\\N")
    assert half == Functor(pl, "\\", N) and str(half) == "N[pl]\\N" and sg != N and hash(sg) != hash(pl)
    assert unifies(N, sg) and unifies(sg, N) and unifies(pl, pl) and not unifies(sg, pl)
    modifier, singular, plural = Functor(N, "/", N), Functor(sg, "/", sg), Functor(pl, "/", pl)
    assert unifies(modifier, singular) and not unifies(plural, Functor(sg, "/", N))
    assert bare(singular) == modifier and with_feature(modifier, "pl") == plural


def test_category_errors_have_positions() -> None:
    with pytest.raises(CcgSyntaxError, match=r"1:6: unexpected end of input"):
        parse_category("(S/NP")
    with pytest.raises(CcgSyntaxError, match=r"1:3: unexpected '/'"):
        parse_category("S//NP")


@settings(max_examples=300, deadline=None)
@given(closed_terms)
def test_term_round_trip_up_to_alpha(term: Term) -> None:
    text = format_term(term)
    assert parse_term(text) == term  # equality is alpha-equivalence (de Bruijn)
    assert format_term(parse_term(text)) == text


@settings(max_examples=300, deadline=None)
@given(closed_terms)
def test_normal_forms_are_idempotent_and_normal(term: Term) -> None:
    try:  # only simply typed terms (all a lexicon has) have a normal form: (lambda f. f(f))(...) has none
        infer_type(term)
    except SemTypeError:
        return
    nf = normalize(term)
    assert is_normal(nf)
    assert normalize(nf) == nf


@settings(max_examples=200, deadline=None)
@given(closed_terms)
def test_normalisation_preserves_types(term: Term) -> None:
    try:
        before = infer_type(term)
    except SemTypeError:
        return
    check_type(normalize(term), _ground(before))  # subject reduction: the normal form has the same type


def _ground(t: SemType) -> SemType:
    if isinstance(t, Arrow):
        return Arrow(_ground(t.arg), _ground(t.result))
    return DslType.OBJECT if isinstance(t, TypeVar) else t


def test_no_capture_on_name_clash() -> None:
    # (lambda x. lambda y. x) applied to the outer y must not be captured by the inner y
    term = parse_term("lambda y. (lambda x. lambda y. x)(y)")
    assert normalize(term) == parse_term("lambda a. lambda b. a")
    assert format_term(normalize(term)) == "lambda y. lambda y1. y"
    # substituting an open term under a binder shifts its free variable
    inner = Lam(App(Var(1, "f"), Var(0, "x")), "x")  # lambda x. f(x) with f free
    assert apply(Lam(Lam(App(Var(1), Var(0)))), Var(5)) == Lam(App(Var(6), Var(0)))
    assert inner != Lam(App(Var(0), Var(0)))


def test_beta_reduction_of_lexical_meanings() -> None:
    verb = parse_term("lambda o. lambda g. do(g(o), pack)")
    prep = parse_term("lambda p. lambda o. goal(o, p, in)")
    flower = parse_term("filter(scene(), flower)")
    box = parse_term("filter(scene(), box)")
    meaning = apply(apply(verb, flower), apply(prep, box))
    assert meaning == parse_term("do(goal(filter(scene(), flower), filter(scene(), box), in), pack)")


def test_constants_do_not_become_variables_when_printed() -> None:
    term = Lam(Op("filter", (Var(0, "x"), Const("x"))), "x")  # binder and constant both named x
    text = format_term(term)
    assert text == "lambda x1. filter(x1, x)"
    assert parse_term(text) == term
    assert rename_constant(parse_term("filter(scene(), red)"), "red", "dax") == parse_term(
        "filter(scene(), dax)"
    )


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("lambda x. filter(x, red)", Arrow(DslType.OBJECT, DslType.OBJECT)),
        ("lambda o. lambda g. do(g(o), pack)", "t1 -> (t1 -> Goal) -> Plan"),
        ("filter(scene(), $WORD)", DslType.OBJECT),
    ],
)
def test_type_inference(text: str, expected: object) -> None:
    found = infer_type(parse_term(text))
    assert (str(found) if isinstance(expected, str) else found) == expected


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("lambda x. filter(red, x)", "argument 1 of filter must be an Object expression"),
        ("lambda x. goal(x, x)", "goal takes (Object, Object, ObjRel) but got 2"),
        ("lambda x. filter(x(x), red)", "cannot apply"),
        ("red", "has no type outside an operation argument"),
    ],
)
def test_type_errors(text: str, fragment: str) -> None:
    with pytest.raises(SemTypeError, match=re.escape(fragment)):
        infer_type(parse_term(text))


def test_check_type_against_category_type() -> None:
    check_type(parse_term("lambda x. x"), Arrow(DslType.OBJECT, DslType.OBJECT))
    with pytest.raises(SemTypeError, match="has type Object but the category needs Object -> Object"):
        check_type(parse_term("filter(scene(), red)"), Arrow(DslType.OBJECT, DslType.OBJECT))


def test_term_errors_have_positions_and_suggestions() -> None:
    with pytest.raises(CcgSyntaxError, match=r"1:11: unknown DSL operation 'filtr'; did you mean 'filter'\?"):
        parse_term("lambda x. filtr(x, red)")
    with pytest.raises(CcgSyntaxError, match=r"1:9: unexpected end of input"):
        parse_term("lambda x")
