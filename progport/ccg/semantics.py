"""Semantic terms of the CCG: lambda terms over DSL operations, with de Bruijn variables.

Variables are de Bruijn indices, so equality and hashing are alpha-equivalence and substitution is
capture-free by construction; binder names are kept only as printing hints. ``apply`` beta-reduces
to normal form, which keys the parser's packed chart cells. ``WordSlot`` is the ``$WORD`` hole of a
lexicon family, filled by ``fill_word``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator

from progport.dsl.signatures import SIGNATURES


class Term:
    """Base of all terms; immutable, hash cached, equality up to alpha-equivalence."""

    __slots__ = ("_free", "_hash", "_normal")

    _hash: int
    _free: int  # 1 + the largest free variable index (0: closed); lets substitution skip subterms
    _normal: bool  # no beta redex inside; lets normalisation skip subterms

    def __hash__(self) -> int:
        return self._hash

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"terms are immutable (cannot set {name!r})")

    def __str__(self) -> str:
        return format_term(self)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({format_term(self)!r})"


class Var(Term):
    """A bound variable: ``index`` counts the binders between it and its lambda (0 = innermost)."""

    __slots__ = ("index", "name")

    index: int
    name: str

    def __init__(self, index: int, name: str = "x") -> None:
        _var_index(self, index)
        _var_name(self, name)
        _term_hash(self, hash(("var", index)))
        _term_free(self, index + 1)
        _term_normal(self, True)

    __hash__ = Term.__hash__

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Var) and other.index == self.index


class Lam(Term):
    """``lambda name. body``; ``name`` is only a printing hint."""

    __slots__ = ("body", "name")

    body: Term
    name: str

    def __init__(self, body: Term, name: str = "x") -> None:
        _lam_body(self, body)
        _lam_name(self, name)
        _term_hash(self, hash(("lam", body._hash)))
        free = body._free
        _term_free(self, free - 1 if free > 0 else 0)
        _term_normal(self, body._normal)

    __hash__ = Term.__hash__

    def __eq__(self, other: object) -> bool:
        return self is other or (
            isinstance(other, Lam) and other._hash == self._hash and other.body == self.body
        )


class App(Term):
    """Application of a term to one argument (``g(o)``); ``f(a, b)`` is ``App(App(f, a), b)``."""

    __slots__ = ("arg", "fn")

    fn: Term
    arg: Term

    def __init__(self, fn: Term, arg: Term) -> None:
        _app_fn(self, fn)
        _app_arg(self, arg)
        _term_hash(self, hash(("app", fn._hash, arg._hash)))
        free, arg_free = fn._free, arg._free
        _term_free(self, free if free >= arg_free else arg_free)
        _term_normal(self, fn._normal and arg._normal and not isinstance(fn, Lam))

    __hash__ = Term.__hash__

    def __eq__(self, other: object) -> bool:
        return self is other or (
            isinstance(other, App)
            and other._hash == self._hash
            and other.fn == self.fn
            and other.arg == self.arg
        )


class Const(Term):
    """A named constant (a concept, relation or action word; its DSL type comes from its slot)."""

    __slots__ = ("name",)

    name: str

    def __init__(self, name: str) -> None:
        _const_name(self, name)
        _term_hash(self, hash(("const", name)))
        _term_free(self, 0)
        _term_normal(self, True)

    __hash__ = Term.__hash__

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Const) and other.name == self.name


class Op(Term):
    """A DSL operation applied to all its arguments: ``filter(x, red)``."""

    __slots__ = ("args", "op")

    op: str
    args: tuple[Term, ...]

    def __init__(self, op: str, args: tuple[Term, ...] = ()) -> None:
        # hash of ("op", op, *argument hashes); the usual arities unrolled (the parser's hot loop)
        args = tuple(args)
        n = len(args)
        if n == 2:
            a, b = args
            key = hash(("op", op, a._hash, b._hash))
            free = a._free if a._free >= b._free else b._free
            normal = a._normal and b._normal
        elif n == 3:
            a, b, c = args
            key = hash(("op", op, a._hash, b._hash, c._hash))
            free = max(a._free, b._free, c._free)
            normal = a._normal and b._normal and c._normal
        else:
            hashes: list[object] = ["op", op]
            free, normal = 0, True
            for a in args:
                hashes.append(a._hash)
                if a._free > free:
                    free = a._free
                if not a._normal:
                    normal = False
            key = hash(tuple(hashes))
        _op_op(self, op)
        _op_args(self, args)
        _term_hash(self, key)
        _term_free(self, free)
        _term_normal(self, normal)

    __hash__ = Term.__hash__

    def __eq__(self, other: object) -> bool:
        return self is other or (
            isinstance(other, Op)
            and other._hash == self._hash
            and other.op == self.op
            and other.args == self.args
        )


class WordSlot(Term):
    """The ``$WORD`` hole of a family template, replaced by the entry's word."""

    __slots__ = ()

    def __init__(self) -> None:
        _term_hash(self, hash("$WORD"))
        _term_free(self, 0)
        _term_normal(self, True)

    __hash__ = Term.__hash__

    def __eq__(self, other: object) -> bool:
        return isinstance(other, WordSlot)


# slot setters of the constructors: terms block attribute assignment (__setattr__ raises), and
# writing through the slot descriptors is about twice as fast as object.__setattr__ (the parser
# builds terms in its hot loop)
_term_hash = Term.__dict__["_hash"].__set__
_term_free = Term.__dict__["_free"].__set__
_term_normal = Term.__dict__["_normal"].__set__
_var_index = Var.__dict__["index"].__set__
_var_name = Var.__dict__["name"].__set__
_lam_body = Lam.__dict__["body"].__set__
_lam_name = Lam.__dict__["name"].__set__
_app_arg = App.__dict__["arg"].__set__
_app_fn = App.__dict__["fn"].__set__
_const_name = Const.__dict__["name"].__set__
_op_args = Op.__dict__["args"].__set__
_op_op = Op.__dict__["op"].__set__

WORD = WordSlot()
NOTHING = Const("empty")
"""Meaning of an ``empty`` (vanishing) word; never part of a program."""


# --- substitution and beta reduction -------------------------------------------------------------


def shift(term: Term, by: int, cutoff: int = 0) -> Term:
    """Add ``by`` to every variable index >= ``cutoff`` (the free variables of ``term``)."""
    if term._free <= cutoff or by == 0:
        return term
    if isinstance(term, Var):
        return Var(term.index + by, term.name) if term.index >= cutoff else term
    if isinstance(term, Lam):
        body = shift(term.body, by, cutoff + 1)
        return term if body is term.body else Lam(body, term.name)
    if isinstance(term, App):
        fn, arg = shift(term.fn, by, cutoff), shift(term.arg, by, cutoff)
        return term if fn is term.fn and arg is term.arg else App(fn, arg)
    if isinstance(term, Op):
        args, changed = [], False
        for a in term.args:
            b = shift(a, by, cutoff)
            changed = changed or b is not a
            args.append(b)
        return Op(term.op, tuple(args)) if changed else term
    return term


def substitute(term: Term, index: int, value: Term) -> Term:
    """Replace variable ``index`` by ``value`` (shifted under binders, so nothing is captured)."""
    if term._free <= index:
        return term
    if value._free == 0:  # closed: shifting it under binders changes nothing
        return _substitute_closed(term, index, value)
    if isinstance(term, Var):
        return value if term.index == index else term
    if isinstance(term, Lam):
        body = substitute(term.body, index + 1, shift(value, 1))
        return term if body is term.body else Lam(body, term.name)
    if isinstance(term, App):
        fn, arg = substitute(term.fn, index, value), substitute(term.arg, index, value)
        return term if fn is term.fn and arg is term.arg else App(fn, arg)
    if isinstance(term, Op):
        args, changed = [], False
        for a in term.args:
            b = substitute(a, index, value)
            changed = changed or b is not a
            args.append(b)
        return Op(term.op, tuple(args)) if changed else term
    return term


def _substitute_closed(term: Term, index: int, value: Term) -> Term:
    """``substitute`` for a closed ``value`` (the parser's case): no shifting, closed parts skipped."""
    if isinstance(term, Op):
        args, changed = [], False
        for a in term.args:
            if a._free > index:  # variables inline: they are most of the arguments with free variables
                b = (
                    (value if a.index == index else a)
                    if type(a) is Var
                    else _substitute_closed(a, index, value)
                )
                if b is not a:
                    changed = True
                    a = b
            args.append(a)
        return Op(term.op, tuple(args)) if changed else term
    if isinstance(term, Var):
        return value if term.index == index else term
    if isinstance(term, App):
        fn, arg = term.fn, term.arg
        new_fn, new_arg = fn, arg
        if fn._free > index:
            new_fn = (
                (value if fn.index == index else fn)
                if type(fn) is Var
                else _substitute_closed(fn, index, value)
            )
        if arg._free > index:
            new_arg = (
                (value if arg.index == index else arg)
                if type(arg) is Var
                else _substitute_closed(arg, index, value)
            )
        return term if new_fn is fn and new_arg is arg else App(new_fn, new_arg)
    if isinstance(term, Lam):
        body = term.body
        if body._free <= index + 1:
            return term
        new_body = _substitute_closed(body, index + 1, value)
        return term if new_body is body else Lam(new_body, term.name)
    return term


def _contract(lam: Lam, arg: Term) -> Term:
    """One beta step: ``(lambda. body) arg``."""
    if arg._free == 0 and lam._free == 0:  # closed into closed: no free variable to shift back
        body = lam.body
        if body._free == 0:
            return body
        if type(body) is Var:  # the identity (its only free variable is the bound one)
            return arg
        return _substitute_closed(body, 0, arg)
    return shift(substitute(lam.body, 0, shift(arg, 1)), -1)


def normalize(term: Term) -> Term:
    """The beta-normal form of ``term`` (normal-order reduction; terms here are simply typed)."""
    if term._normal:
        return term
    if isinstance(term, App):
        fn = normalize(term.fn)
        if isinstance(fn, Lam):
            return normalize(_contract(fn, term.arg))
        arg = normalize(term.arg)
        return term if fn is term.fn and arg is term.arg else App(fn, arg)
    if isinstance(term, Lam):
        body = normalize(term.body)
        return term if body is term.body else Lam(body, term.name)
    if isinstance(term, Op):
        args, changed = [], False
        for a in term.args:
            if not a._normal:
                b = normalize(a)
                if b is not a:
                    changed = True
                    a = b
            args.append(a)
        return Op(term.op, tuple(args)) if changed else term
    return term


def apply(fn: Term, arg: Term) -> Term:
    """Normal form of ``fn(arg)`` for normal-form ``fn`` and ``arg``."""
    if isinstance(fn, Lam):
        result = _contract(fn, arg)
        return result if result._normal else normalize(result)
    return App(fn, arg)


def is_normal(term: Term) -> bool:
    """True when ``term`` contains no beta redex."""
    return term._normal


def is_closed(term: Term) -> bool:
    """True when ``term`` has no free variables."""
    return term._free == 0


def fill_word(term: Term, word: str) -> Term:
    """Replace every ``$WORD`` hole by the constant ``word``."""
    if isinstance(term, WordSlot):
        return Const(word)
    if isinstance(term, Lam):
        return Lam(fill_word(term.body, word), term.name)
    if isinstance(term, App):
        return App(fill_word(term.fn, word), fill_word(term.arg, word))
    if isinstance(term, Op):
        return Op(term.op, tuple(fill_word(a, word) for a in term.args))
    return term


def abstract_word(term: Term, word: str) -> Term:
    """Replace the constant ``word`` by a ``$WORD`` hole (the template an entry instantiates)."""
    if isinstance(term, Const):
        return WORD if term.name == word else term
    if isinstance(term, Lam):
        return Lam(abstract_word(term.body, word), term.name)
    if isinstance(term, App):
        return App(abstract_word(term.fn, word), abstract_word(term.arg, word))
    if isinstance(term, Op):
        return Op(term.op, tuple(abstract_word(a, word) for a in term.args))
    return term


def subterms(term: Term) -> Iterator[Term]:
    """``term`` and all its sub-terms, pre-order."""
    yield term
    if isinstance(term, Lam):
        yield from subterms(term.body)
    elif isinstance(term, App):
        yield from subterms(term.fn)
        yield from subterms(term.arg)
    elif isinstance(term, Op):
        for a in term.args:
            yield from subterms(a)


def constants(term: Term) -> set[str]:
    """Names of the constants in ``term``."""
    return {t.name for t in subterms(term) if isinstance(t, Const)}


def action_constants(term: Term) -> list[str]:
    """Names of the Action constants in ``term`` (the last argument of each ``do``), left to right."""
    return [
        t.args[-1].name
        for t in subterms(term)
        if isinstance(t, Op) and t.op == "do" and isinstance(t.args[-1], Const)
    ]


def rename_constant(term: Term, old: str, new: str) -> Term:
    """``term`` with constant ``old`` renamed to ``new``."""
    return fill_word(abstract_word(term, old), new)


# --- printing ------------------------------------------------------------------------------------

_PLAIN = re.compile(r"\w+")
RESERVED = frozenset({"lambda", "empty", *SIGNATURES})


def format_term(term: Term) -> str:
    """Text form (``lambda x. filter(x, red)``) that ``parse_term`` reads back to an equal term."""
    return _fmt(term, [], constants(term))


def _fresh(hint: str, taken: set[str]) -> str:
    base = hint if _PLAIN.fullmatch(hint) and not hint[0].isdigit() else "x"
    base = base.rstrip("0123456789") or "x"
    if base not in taken and base not in RESERVED:
        return base
    n = 1
    while f"{base}{n}" in taken or f"{base}{n}" in RESERVED:
        n += 1
    return f"{base}{n}"


def _fmt(term: Term, scope: list[str], consts: set[str]) -> str:
    if isinstance(term, Var):
        if term.index < len(scope):
            return scope[-1 - term.index]
        return term.name  # a free variable (only in sub-terms shown in messages)
    if isinstance(term, Const):
        name = term.name
        if _PLAIN.fullmatch(name) and name not in scope and name != "lambda":
            return name
        return json.dumps(name, ensure_ascii=False)
    if isinstance(term, WordSlot):
        return "$WORD"
    if isinstance(term, Op):
        return f"{term.op}({', '.join(_fmt(a, scope, consts) for a in term.args)})"
    if isinstance(term, Lam):
        name = _fresh(term.name, set(scope) | consts)
        return f"lambda {name}. {_fmt(term.body, [*scope, name], consts)}"
    assert isinstance(term, App)
    head: Term = term
    args: list[Term] = []
    while isinstance(head, App):
        args.append(head.arg)
        head = head.fn
    args.reverse()
    head_text = _fmt(head, scope, consts)
    if not isinstance(head, Var):
        head_text = f"({head_text})"
    return f"{head_text}({', '.join(_fmt(a, scope, consts) for a in args)})"
