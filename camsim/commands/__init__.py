"""CLI commands, one module each (the three studies share ``study``): its arguments (``add_arguments``) and
``main``, nothing else, listed in ``camsim.cli.COMMANDS``."""
