"""What one ``act`` request comes to, as the JSON record ``progport act`` prints and ``POST /act`` returns.

One function builds the record for every outcome, so the command and the server (``progport serve``)
cannot drift apart: acted (``Decision.to_json``), no reading (``"ok": false`` with the parser's
``error``), nothing in the scene matches a word (``nothing_matches_json``) or a concept grounded below
``min_confidence`` (``Abstained.to_json``). Other errors (a goal no action module carries out) are
raised as they are (``ProgportError``). The outcome also keeps what the step picture draws.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from progport.core.records import Observation, Privileged
    from progport.pipeline.api import Policy

Kind = Literal["acted", "no-parse", "not-acted"]


@dataclass(frozen=True)
class Outcome:
    """``record``: the JSON object; ``kind``: acted, no-parse (no reading of the sentence) or not-acted
    (nothing matches, abstained); ``program_text``, ``trace``, ``result``, ``note``: what the step
    picture shows (the masks computed, the action if any, why it did not act)."""

    kind: Kind
    record: dict[str, Any]
    program_text: str
    trace: Any
    result: Any
    note: str


def act_outcome(
    policy: Policy, obs: Observation, privileged: Privileged | None, min_confidence: float | None
) -> Outcome:
    """Parse, ground and act on a checked ``obs``; ``min_confidence`` None: the grounding's calibrated
    default (``Policy.default_min_confidence``)."""
    from progport.dsl.executor import NothingMatches
    from progport.errors import DataError
    from progport.pipeline.api import Abstained, nothing_matches_json
    from progport.pipeline.rollout.policy import InstructionNotUnderstood

    instruction = obs.instruction
    parsed = policy.parse(instruction)
    if parsed is not None and parsed.program is None:
        error = parsed.failure.to_json() if parsed.failure else {"message": "no reading"}
        record = {"instruction": instruction, "ok": False, "error": error}
        return Outcome("no-parse", record, "", None, None, f"no reading: {error.get('message', '')}")
    program_text = (parsed.program_text or "") if parsed is not None else ""
    threshold = policy.default_min_confidence if min_confidence is None else min_confidence
    try:
        decision = policy.decide(obs, privileged, threshold)
    except InstructionNotUnderstood as err:  # pragma: no cover - parsed above
        raise DataError(str(err)) from None
    except NothingMatches as err:
        record = nothing_matches_json(instruction, program_text, err)
        return Outcome("not-acted", record, program_text, err.trace, None, f"not acted on: {err}")
    except Abstained as err:
        step = err.decision.step
        return Outcome("not-acted", err.to_json(), step.program_text, step.trace, step.result, f"not acted on: {err}")
    step = decision.step
    return Outcome("acted", decision.to_json(), step.program_text, step.trace, step.result, "")
