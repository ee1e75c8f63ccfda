"""Pictures for people: per-step module masks, scenes, loss curves."""
