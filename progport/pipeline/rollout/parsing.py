"""Instructions parsed once per distinct text (episodes repeat their instructions step after step)."""

from __future__ import annotations

from progport.ccg.parser import Parser
from progport.ccg.results import ParseResult


class InstructionCache:
    """Parses each distinct instruction once."""

    def __init__(self, parser: Parser) -> None:
        self.parser = parser
        self._results: dict[str, ParseResult] = {}

    def parse(self, text: str) -> ParseResult:
        if text not in self._results:
            self._results[text] = self.parser.parse(text)
        return self._results[text]
