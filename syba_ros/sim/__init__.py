"""Synthetic scenes with exact ground truth, for tests and benchmarks."""
