"""Frozen pretrained text encoders shared by the learned grounding and the language-conditioned baselines."""
