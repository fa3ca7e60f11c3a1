"""Benchmarks of manipquat (run: python -m benchmarks.run)."""
