"""
Synthetic scenes with exact ground truth, for tests and benchmarks.

See docs/architecture.md, "Layers".
"""
