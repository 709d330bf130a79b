"""Benchmark engines behind ``gonio bench``: speed against error, side by side."""
