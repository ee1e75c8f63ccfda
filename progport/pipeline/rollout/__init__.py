"""Closing the loop: instruction -> program -> masks -> action -> simulator, for whole episodes."""
