"""The ``gt`` grounding backend: the paper's ground-truth ablation (Table 3), as an op-table variant.

``goal`` is replaced, in this module only, by the simulator's masks of the objects the current goal
must move and of its target location; everything else in the pipeline is unchanged. Individual
filters are still grounded (for pictures and traces) from metadata, like the oracle.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from progport.backends.grounding.base import GROUNDING
from progport.backends.grounding.oracle import OracleGrounding
from progport.dsl.executor import MASK_OPS, Context, ExecutionError, GoalValue
from progport.dsl.interpreter import OpTable
from progport.dsl.objects import ObjectSet


def ground_truth_goal(ctx: Context, pick: ObjectSet, place: ObjectSet, relation: str) -> GoalValue:
    """``goal`` with the simulator's target masks in place of the grounded pick and place sets."""
    privileged = ctx.privileged
    if privileged is None or privileged.pick_target is None or privileged.place_target is None:
        raise ExecutionError(
            "gt grounding needs the simulator's pick_target/place_target masks, "
            "which this observation does not carry (e.g. an image given by file)"
        )
    return GoalValue(
        ObjectSet(privileged.pick_target.astype(np.float32)),
        ObjectSet(privileged.place_target.astype(np.float32)),
        relation,
    )


GROUND_TRUTH_OPS = MASK_OPS.extended({"goal": ground_truth_goal})
"""The executor's op table with ground-truth goals: the one place the GT ablation is defined."""


@GROUNDING.register("gt")
class GroundTruthGrounding(OracleGrounding):
    """Oracle filters, ground-truth goals (``GROUND_TRUTH_OPS``)."""

    name: ClassVar[str] = "gt"
    ops: ClassVar[OpTable | None] = GROUND_TRUTH_OPS
