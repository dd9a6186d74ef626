"""The ``tangentkit`` command line: one module per subcommand, shared error handling in ``main``."""
