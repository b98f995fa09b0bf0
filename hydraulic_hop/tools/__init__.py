"""Benchmarks: env and update throughput (bench) and the training race against SB3."""
