"""Training and evaluation of the learned grounding from demonstrations (``progport grounding``)."""
