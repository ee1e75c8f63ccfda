"""The ``maskclip`` grounding backend: the paper's MaskCLIP filter module on open_clip weights.

Importing this module registers the backend (entry point ``progport.grounding``: ``maskclip``) and
stays light; torch and open_clip load when a backend is built.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from progport.backends.grounding.base import GROUNDING, GroundingBackend
from progport.backends.grounding.maskclip.config import MaskCLIPConfig
from progport.errors import ConfigError
from progport.tasks.records import Observation

if TYPE_CHECKING:
    from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder


@GROUNDING.register("maskclip")
class MaskCLIPGrounding(GroundingBackend):
    """Soft masks from MaskCLIP dense CLIP features; options are ``MaskCLIPConfig`` fields."""

    name: ClassVar[str] = "maskclip"

    def __init__(self, config: MaskCLIPConfig | None = None, **options: Any) -> None:
        if config is not None and options:
            raise ConfigError(
                f"give MaskCLIP either a config or options, not both (options: {sorted(options)})"
            )
        from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder

        self.config = config if config is not None else MaskCLIPConfig(**options)
        self.grounder: MaskCLIPGrounder = MaskCLIPGrounder.from_config(self.config)

    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        """(320, 160) float32 mask in [0, 1] of ``concept`` on the observation's colour heightmap."""
        return self.grounder.ground(obs.rgb, concept)
