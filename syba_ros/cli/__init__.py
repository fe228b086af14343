"""
The `syba_ros` command line, one module per subcommand.

See docs/reliability.md, "Command line".
"""
