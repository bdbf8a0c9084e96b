"""Results: the result folder written and read back, figures, map exports."""
