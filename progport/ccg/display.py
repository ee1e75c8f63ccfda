"""Plain-text rendering of parse results (program, type, novel words, derivation) for the CLI and logs."""

from __future__ import annotations

from progport.ccg.results import ParseResult
from progport.dsl.typecheck import typecheck


def format_result(result: ParseResult, explain: bool = False) -> str:
    """A few indented lines describing one parsed (or failed) instruction."""
    lines = [result.text]
    if not result.ok:
        failure = result.failure
        assert failure is not None
        lines.append(f"  error:     {failure.message}")
        if failure.fragments:
            pieces = "  ".join(f"[{f.text}] {'/'.join(f.categories) or '?'}" for f in failure.fragments[:12])
            more = f"  ... ({len(failure.fragments)} fragments)" if len(failure.fragments) > 12 else ""
            lines.append(f"  fragments: {pieces}{more}")
        return "\n".join(lines)
    for rank, reading in enumerate(result.readings, start=1):
        prefix = "  " if len(result.readings) == 1 else f"  {rank}. "
        lines.append(f"{prefix}program:   {reading.program_text}")
        pad = " " * len(prefix)
        lines.append(f"{pad}type:      {typecheck(reading.program)}")
        lines.append(f"{pad}score:     {reading.score:.4f}  ({reading.derivations} derivation(s))")
        for word in reading.novel_words:
            lines.append(
                f"{pad}novel:     {word.word!r} bootstrapped as {word.category} : {word.semantics} "
                f"(log prior {word.log_prior:.3f})"
            )
            note = word.action_note()
            if note is not None:
                lines.append(f"{pad}action:    {note}")
        if explain and rank == 1:
            lines.append(f"{pad}derivation:")
            lines.extend(f"{pad}  {row}" for row in reading.derivation.format().splitlines())
    if result.margin is not None:
        flag = "  (near tie)" if result.near_tie else ""
        lines.append(f"  margin:    {result.margin:.4f} over the next reading{flag}")
    return "\n".join(lines)
