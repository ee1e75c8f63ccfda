"""The text form of programs: ``do(goal(filter(scene(), red), filter(scene(), box), in), pack)``.

The functions live in ``progport.dsl.program`` beside the nodes they print (``Call.__str__`` uses
them, and a printer that imported the nodes back made a circle); this module keeps their import path.
"""

from __future__ import annotations

from progport.dsl.program import format_constant, format_program

__all__ = ["format_constant", "format_program"]
