"""A generic multi-phase Gauss pseudospectral optimal control layer.

It knows nothing about radars. Describe phases (``Phase``), put them in a ``Problem``
and call ``solve``; see docs/ocp.md.
"""

from radarplan.planning.ocp.bounds import Bounds
from radarplan.planning.ocp.cache import SolverCache
from radarplan.planning.ocp.collocation import METHODS, Collocation, Gauss, Radau
from radarplan.planning.ocp.guess import Guess
from radarplan.planning.ocp.mesh import Refinement, mesh_within, refine_mesh, refine_problem
from radarplan.planning.ocp.problem import (
    BoundaryConstraint,
    Endpoints,
    Link,
    Mesh,
    Parameter,
    PathConstraint,
    Phase,
    Problem,
    ProblemDefinitionError,
)
from radarplan.planning.ocp.solution import PhaseSolution
from radarplan.planning.ocp.solve import (
    ACCEPT,
    Build,
    Result,
    RoundStats,
    Saved,
    SolveStats,
    Status,
    laid_out,
    restore,
    solve,
)

__all__ = [
    "ACCEPT", "BoundaryConstraint", "Bounds", "Build", "Collocation", "Endpoints", "Gauss",
    "Guess", "Link", "METHODS", "Mesh", "Parameter", "PathConstraint", "Phase", "PhaseSolution",
    "Problem",
    "ProblemDefinitionError", "Radau", "Refinement", "Result", "RoundStats", "SolveStats",
    "Saved", "SolverCache", "Status", "laid_out", "mesh_within", "refine_mesh", "refine_problem",
    "restore", "solve",
]
