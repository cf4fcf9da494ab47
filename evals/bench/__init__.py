"""Frozen-state benchmarks: models and reference policies asked, scored, reported, ranked and probed."""
