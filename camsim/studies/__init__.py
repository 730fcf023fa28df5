"""Parameter sweeps (``camsim study NAME``): each renders once where it can, writes a CSV table, plots and
a contact sheet."""
