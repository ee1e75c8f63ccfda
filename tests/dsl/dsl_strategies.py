"""Hypothesis strategies for well-typed DSL programs (shared by the DSL tests)."""

from __future__ import annotations

from hypothesis import strategies as st

from progport.dsl import Call, Constant, DslType

# Plain words, odd names (quoted in text form) and names that collide with operation names.
names = st.one_of(
    st.sampled_from(["red", "box", "in", "left", "pack", "scene", "filter", "a", "r", "3d"]),
    st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]), min_size=1, max_size=6),
)


def constants(kind: DslType) -> st.SearchStrategy[Constant]:
    return names.map(lambda n: Constant(kind, n))


objects: st.SearchStrategy[Call] = st.recursive(
    st.just(Call("scene")),
    lambda inner: st.one_of(
        st.tuples(inner, constants(DslType.OBJ_PROP)).map(lambda a: Call("filter", a)),
        st.tuples(inner, inner, constants(DslType.OBJ_REL)).map(lambda a: Call("relate", a)),
        st.tuples(inner, inner).map(lambda a: Call("obj_union", a)),
    ),
    max_leaves=6,
)
goals = st.tuples(objects, objects, constants(DslType.OBJ_REL)).map(lambda a: Call("goal", a))
dos = st.tuples(st.lists(goals, min_size=1, max_size=3), constants(DslType.ACTION)).map(
    lambda a: Call("do", (*a[0], a[1]))
)
plans: st.SearchStrategy[Call] = st.recursive(
    dos, lambda inner: st.tuples(inner, inner).map(lambda a: Call("action_concat", a)), max_leaves=3
)
