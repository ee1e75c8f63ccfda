"""The CCG of ProgramPort: lexicon files, categories, lambda terms, the chart parser, bootstrapping."""

from progport.ccg.categories import (
    CONJ,
    EMPTY,
    AtomicCategory,
    Category,
    Functor,
    format_category,
)
from progport.ccg.lexicon import (
    LexicalEntry,
    Lexicon,
    LexiconError,
    default_lexicon_path,
    lexicon_from_text,
    load_lexicon,
)
from progport.ccg.parser import Parser, ParserConfig
from progport.ccg.results import (
    FailedCombination,
    Fragment,
    NovelWord,
    ParseFailure,
    ParseResult,
    Reading,
    UnknownWord,
)
from progport.ccg.semantics import Term, format_term
from progport.ccg.syntax import parse_category, parse_term

__all__ = [
    "CONJ",
    "EMPTY",
    "AtomicCategory",
    "Category",
    "FailedCombination",
    "Fragment",
    "Functor",
    "LexicalEntry",
    "Lexicon",
    "LexiconError",
    "NovelWord",
    "ParseFailure",
    "ParseResult",
    "Parser",
    "ParserConfig",
    "Reading",
    "Term",
    "UnknownWord",
    "default_lexicon_path",
    "format_category",
    "format_term",
    "lexicon_from_text",
    "load_lexicon",
    "parse_category",
    "parse_term",
]
