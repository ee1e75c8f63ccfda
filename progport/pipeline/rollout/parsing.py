"""Instructions parsed once per distinct text (episodes repeat their instructions step after step)."""

from __future__ import annotations

from progport.ccg.parser import Parser
from progport.ccg.results import ParseResult

MAX_CACHED = 4096
"""Distinct instructions kept, the oldest dropped first: a long-running ``progport serve`` sent ever new
sentences must not grow without bound (an episode has one or a few)."""


class InstructionCache:
    """Parses each distinct instruction once (the last ``MAX_CACHED`` of them are kept)."""

    def __init__(self, parser: Parser) -> None:
        self.parser = parser
        self._results: dict[str, ParseResult] = {}

    def parse(self, text: str) -> ParseResult:
        result = self._results.get(text)
        if result is None:
            result = self.parser.parse(text)
            if len(self._results) >= MAX_CACHED:
                del self._results[next(iter(self._results))]
            self._results[text] = result
        return result
