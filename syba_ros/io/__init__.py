"""
File input and output of the command line: frame sources, calibrations, atomic outputs, signals.

See docs/architecture.md, "Files by responsibility".
"""
