"""CLI commands, one module each: its arguments (``add_arguments``) and ``main``, listed in
``camsim.cli.COMMANDS``."""
