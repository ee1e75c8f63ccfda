"""The ``maskclip`` grounding backend: the paper's MaskCLIP filter module on open_clip weights.

Importing this module registers the backend (entry point ``progport.grounding``: ``maskclip``) and
stays light; torch and open_clip load when a backend is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from progport.backends.grounding.base import GROUNDING, Grounding
from progport.backends.grounding.maskclip.config import MaskCLIPConfig
from progport.backends.grounding.objectness import SCENE_MAPS
from progport.core.records import Observation

if TYPE_CHECKING:
    from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder


@GROUNDING.register("maskclip")
class MaskCLIPGrounding(Grounding):
    """Soft masks from MaskCLIP dense CLIP features; options are ``MaskCLIPConfig`` fields.

    Vision only: it reads the colour heightmap, and ``scene()`` is the paper's uniform map or, with
    ``scene_map="height"``, the heightmap's objectness (``objectness.height_objectness``).
    """

    name: ClassVar[str] = "maskclip"
    Options: ClassVar[type[MaskCLIPConfig]] = MaskCLIPConfig

    def __init__(self, config: MaskCLIPConfig | None = None) -> None:
        from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder

        self.config = config if config is not None else MaskCLIPConfig()
        self.grounder: MaskCLIPGrounder = MaskCLIPGrounder.from_config(self.config)

    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        """(320, 160) float32 mask in [0, 1] of ``concept`` on the observation's colour heightmap."""
        return self.grounder.ground(obs.rgb, concept)

    def scene(self, obs: Observation) -> np.ndarray:
        """``scene()`` from pixels only (``scene_map`` option)."""
        return SCENE_MAPS.get(self.config.scene_map)(obs)
