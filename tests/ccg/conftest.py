"""Shared fixtures of the CCG tests: the shipped lexicon and one parser over it."""

from __future__ import annotations

import pytest

from progport.ccg import Lexicon, Parser, load_lexicon


@pytest.fixture(scope="session")
def lexicon() -> Lexicon:
    return load_lexicon()


@pytest.fixture(scope="session")
def parser(lexicon: Lexicon) -> Parser:
    return Parser(lexicon)
