"""
The benchmarks, one module each, run as `syba_ros bench NAME`.

See docs/benchmark.md, "Run".
"""
