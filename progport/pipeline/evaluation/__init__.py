"""Evaluation of trained runs: episodes per task, results tables in the layout of the paper."""
