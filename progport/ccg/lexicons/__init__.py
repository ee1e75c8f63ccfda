"""The lexicons shipped with progport (``benchmark.lex``: the 16 benchmark tasks, train vocabulary)."""
