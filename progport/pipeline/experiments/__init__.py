"""``progport experiment``: the paper's tables (1-3, 6) as resumable train-and-evaluate runs beside the paper."""
