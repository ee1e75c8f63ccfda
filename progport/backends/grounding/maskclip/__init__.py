"""MaskCLIP grounding on open_clip: dense CLIP features scored against prompt-ensembled concepts.

Importing this package stays light (no torch); ``backend`` registers ``maskclip`` in ``GROUNDING`` and
loads torch and open_clip only when a backend is built. The installed open_clip and torch are checked
against progport's tested ranges first (metadata only), so an untested release fails in one line.
"""

from progport.requirements import check_installed

check_installed("open-clip-torch", "the maskclip grounding backend")
check_installed("torch", "the maskclip grounding backend")

from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV, MaskCLIPConfig  # noqa: E402

__all__ = ["CHECKPOINT_ENV", "MaskCLIPConfig"]
