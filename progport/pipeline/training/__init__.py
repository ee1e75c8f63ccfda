"""Imitation training data: demonstrations -> grounded samples for the learned action modules."""
