"""Training and evaluation of the learned grounding from demonstrations (``progport grounding``).

``progport.pipeline.grounding`` is this package's deprecated alias.
"""
