"""MaskCLIP grounding on open_clip: dense CLIP features scored against prompt-ensembled concepts.

Importing this package stays light (no torch); ``backend`` registers ``maskclip`` in ``GROUNDING`` and
loads torch and open_clip only when a backend is built.
"""

from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV, MaskCLIPConfig

__all__ = ["CHECKPOINT_ENV", "MaskCLIPConfig"]
