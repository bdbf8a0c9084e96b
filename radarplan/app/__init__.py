"""Front ends: the command line, the Python API, batch runs, sweeps, simulate."""
