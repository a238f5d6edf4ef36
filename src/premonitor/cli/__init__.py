"""The ``premonitor`` command line: one module per subcommand."""
