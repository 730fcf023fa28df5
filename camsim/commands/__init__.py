"""CLI commands in their own modules (see ``camsim.cli.EXTENSIONS``)."""
