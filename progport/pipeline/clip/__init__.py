"""Pretraining a small CLIP of progport's own: its captioned-image corpus (``progport clip corpus``)."""
