"""Hypothesis strategies for categories and lambda terms."""

from __future__ import annotations

from hypothesis import strategies as st

from progport.ccg.categories import AtomicCategory, Category, Functor
from progport.ccg.semantics import App, Const, Lam, Op, Term, Var

primitives = st.builds(
    AtomicCategory,
    st.sampled_from(["S", "NP", "N", "PP", "conj", "X1", "Ünï"]),
    st.sampled_from([None, None, "sg", "pl"]),  # features: N[sg], N[pl]
)
categories: st.SearchStrategy[Category] = st.recursive(
    primitives,
    lambda inner: st.builds(Functor, inner, st.sampled_from(["/", "\\"]), inner),
    max_leaves=6,
)

# Names that clash with each other, with constants, with operation names and with keywords.
hint_names = st.sampled_from(["x", "y", "x1", "red", "filter", "lambda", "empty", "o", "ü"])
const_names = st.sampled_from(["red", "x", "y", "in", "pack", "filter", "a b", 'q"uote', "lambda"])


@st.composite
def terms(draw: st.DrawFn, depth: int = 0, max_depth: int = 4) -> Term:
    """Closed-or-open terms over ``depth`` enclosing binders (variables index only those)."""
    choices = ["const", "op0"]
    if depth > 0:
        choices.append("var")
    if max_depth > 0:
        choices += ["lam", "app", "op1", "op2"]
    kind = draw(st.sampled_from(choices))
    if kind == "var":
        return Var(draw(st.integers(0, depth - 1)), draw(hint_names))
    if kind == "const":
        return Const(draw(const_names))
    if kind == "op0":
        return Op("scene", ())
    if kind == "lam":
        return Lam(draw(terms(depth + 1, max_depth - 1)), draw(hint_names))
    if kind == "app":
        fn = draw(terms(depth, max_depth - 1))
        if isinstance(fn, Const | Op):  # heads must be variables or lambdas to be writable
            fn = Lam(fn, draw(hint_names))
        return App(fn, draw(terms(depth, max_depth - 1)))
    if kind == "op1":
        return Op("filter", (draw(terms(depth, max_depth - 1)), Const(draw(const_names))))
    return Op("obj_union", (draw(terms(depth, max_depth - 1)), draw(terms(depth, max_depth - 1))))


closed_terms = terms()
