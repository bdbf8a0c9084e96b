"""A generic multi-phase Gauss pseudospectral optimal control layer.

It knows nothing about radars. Describe phases (``Phase``), put them in a ``Problem``
and call ``solve``; see docs/ocp.md.
"""

from radarplan.ocp.bounds import Bounds
from radarplan.ocp.guess import Guess
from radarplan.ocp.mesh import Refinement
from radarplan.ocp.problem import (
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
from radarplan.ocp.solution import PhaseSolution
from radarplan.ocp.solve import METHODS, Build, Result, RoundStats, SolveStats, Status, solve

__all__ = [
    "BoundaryConstraint", "Bounds", "Build", "Endpoints", "Guess", "Link", "METHODS", "Mesh", "Parameter",
    "PathConstraint", "Phase", "PhaseSolution", "Problem", "ProblemDefinitionError",
    "Refinement", "Result", "RoundStats", "SolveStats", "Status", "solve",
]
