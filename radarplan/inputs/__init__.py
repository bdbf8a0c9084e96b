"""Inputs: the scenario schema and the loaders of every file a scenario names."""
