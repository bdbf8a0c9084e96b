"""radarplan: tactical trajectory planning for low-observable aircraft against radar networks.

``radarplan.solve(scenario, overrides=...)`` plans, verifies and returns a ``PlanResult``;
``validate`` and ``simulate`` mirror their commands
(docs/api.md); the rest is imported on first use, so ``import radarplan`` stays light.
"""

import os

# OpenBLAS's second thread spins while MUMPS factors our sparse systems: 1.6 times the CPU
# time, and a fifth more wall time with a worker process beside (docs/performance.md). Set
# before casadi, numpy or scipy load it; a user's own setting stands.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"

_API = ("solve", "validate", "simulate", "PlanResult", "PlanningError", "InfeasibleScenario",
        "ScenarioError")


def __getattr__(name):
    if name in _API:
        from radarplan.app import api
        return getattr(api, name)
    raise AttributeError(f"module 'radarplan' has no attribute {name!r}")


def __dir__():
    # What completion offers (IPython, editors): the API too, though imported on first use.
    return sorted({*globals(), *_API})


__all__ = [*_API, "__version__"]
