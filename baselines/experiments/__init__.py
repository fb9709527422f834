"""The experiments built on the trainers: the paper's tables, the whole comparison (reproduce),
the seed study, its budget curve and best-response test, the statistics, the grid search.
No trainer and nothing of the env package imports them."""
