"""The ``gt`` grounding backend: the paper's ground-truth ablation (Table 3).

The pick mask is the simulator's segmentation of the objects the current goal must move and the
place mask that of its target location; everything else in the pipeline is unchanged. Individual
filters are still grounded (for pictures and traces) from metadata, like the oracle.
"""

from __future__ import annotations

import numpy as np

from progport.backends.grounding.base import GROUNDING
from progport.backends.grounding.oracle import OracleGrounding
from progport.errors import ProgportError
from progport.tasks.records import Observation


@GROUNDING.register("gt")
class GroundTruthGrounding(OracleGrounding):
    """Replaces the goal's pick/place groundings with the simulator's target masks."""

    name = "gt"

    def goal_masks(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        if obs.pick_target is None or obs.place_target is None:
            raise ProgportError(
                "gt grounding needs the simulator's pick_target/place_target masks, "
                "which this observation does not carry (e.g. an image given by file)"
            )
        return obs.pick_target.astype(np.float32), obs.place_target.astype(np.float32)
