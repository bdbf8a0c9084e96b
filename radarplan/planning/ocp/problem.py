"""Describing a multi-phase optimal control problem (no numerics here).

User functions receive CasADi symbols: ``x`` (state column), ``u`` (control column),
``t`` (time), ``p`` (static parameters column) and return CasADi expressions:

- ``dynamics(x, u, t, p)`` -> state rate (n_x column)
- ``lagrange(x, u, t, p)`` -> running cost (scalar), integrated over the phase
- ``integrals(x, u, t, p)`` -> integrands (column); their integrals over the phase are
  ``e.q`` in the endpoint functions, as GPOPS-II's integral variables
- ``PathConstraint.fn(x, u, t, p)`` -> column held within [lower, upper] at every node
- ``mayer(e, p)`` and ``BoundaryConstraint.fn(e, p)`` with ``e`` an ``Endpoints``
- ``Link.fn(a, b, p)`` with the endpoints of two phases
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

Bound = float | tuple[float, float]
INF = np.inf


class ProblemDefinitionError(ValueError):
    """A problem description that cannot be transcribed (wrong shapes, reversed bounds...)."""


@dataclass(frozen=True)
class Endpoints:
    """Symbols of a phase's initial and final time and state, and its integrals ``q``."""

    t0: object
    x0: object
    tf: object
    xf: object
    q: object = None


@dataclass(frozen=True)
class Mesh:
    """Interval breakpoints on [0, 1] of the phase and collocation nodes per interval."""

    nodes: tuple[int, ...]
    breaks: tuple[float, ...]

    @staticmethod
    def uniform(intervals: int = 1, nodes: int = 10) -> Mesh:
        if intervals < 1 or nodes < 1:
            raise ProblemDefinitionError("a mesh needs at least one interval and one node")
        return Mesh(tuple([nodes] * intervals), tuple(np.linspace(0.0, 1.0, intervals + 1)))

    def __post_init__(self):
        if len(self.breaks) != len(self.nodes) + 1:
            raise ProblemDefinitionError(
                f"mesh: {len(self.nodes)} intervals need {len(self.nodes) + 1} breaks, "
                f"got {len(self.breaks)}")
        b = np.asarray(self.breaks)
        if b[0] != 0.0 or b[-1] != 1.0 or np.any(np.diff(b) <= 0):
            raise ProblemDefinitionError("mesh breaks must increase strictly from 0 to 1")
        if min(self.nodes) < 1:
            raise ProblemDefinitionError("every mesh interval needs at least one node")

    def halved_where(self, fractions) -> Mesh:
        """The mesh with every interval that holds one of ``fractions`` (of the phase,
        0 to 1) cut in two halves of the same degree."""
        nodes, breaks = [], [0.0]
        for k, n in enumerate(self.nodes):
            a, b = self.breaks[k], self.breaks[k + 1]
            if any(a <= f <= b for f in fractions):
                nodes += [n, n]
                breaks += [0.5 * (a + b), b]
            else:
                nodes.append(n)
                breaks.append(b)
        return Mesh(tuple(nodes), tuple(breaks))


@dataclass(frozen=True)
class PathConstraint:
    fn: Callable
    lower: float | Sequence[float] = -INF
    upper: float | Sequence[float] = 0.0
    name: str = "path"


@dataclass(frozen=True)
class BoundaryConstraint:
    fn: Callable
    lower: float | Sequence[float] = 0.0
    upper: float | Sequence[float] = 0.0
    name: str = "boundary"


@dataclass
class Phase:
    """One phase: its variables, bounds, dynamics, costs, constraints and mesh.

    Bounds are given by variable name: a number fixes the value, a ``(lower, upper)``
    pair bounds it, and a missing name leaves it free.  ``initial`` and ``final``
    bound the state at the phase ends on top of ``state_bounds``.
    """

    name: str
    states: Sequence[str]
    controls: Sequence[str]
    dynamics: Callable
    state_bounds: Mapping[str, Bound] = field(default_factory=dict)
    control_bounds: Mapping[str, Bound] = field(default_factory=dict)
    initial: Mapping[str, Bound] = field(default_factory=dict)
    final: Mapping[str, Bound] = field(default_factory=dict)
    t0: Bound = 0.0
    # Required: a phase whose end time is left free on (0, inf) lets IPOPT shrink it to
    # nothing (bound relaxation lets tf go slightly negative) or grow it without end.
    tf: Bound | None = None
    duration: Bound = (0.0, INF)
    lagrange: Callable | None = None
    integrals: Callable | None = None
    mayer: Callable | None = None
    path: Sequence[PathConstraint] = ()
    boundary: Sequence[BoundaryConstraint] = ()
    mesh: Mesh = field(default_factory=Mesh.uniform)
    bound_between_nodes: bool = True

    def __post_init__(self):
        self.states, self.controls = tuple(self.states), tuple(self.controls)
        self.path, self.boundary = tuple(self.path), tuple(self.boundary)
        names = self.states + self.controls
        if len(set(names)) != len(names):
            raise ProblemDefinitionError(f"phase {self.name!r}: state and control names "
                                         "must be unique")
        if not self.states:
            raise ProblemDefinitionError(f"phase {self.name!r}: needs at least one state")
        for label, bounds, allowed in (("state_bounds", self.state_bounds, self.states),
                                       ("initial", self.initial, self.states),
                                       ("final", self.final, self.states),
                                       ("control_bounds", self.control_bounds, self.controls)):
            for key, value in bounds.items():
                if key not in allowed:
                    raise ProblemDefinitionError(
                        f"phase {self.name!r}: {label} names unknown variable {key!r}")
                as_interval(value, f"phase {self.name!r}: {label}[{key!r}]")
        if self.tf is None:
            raise ProblemDefinitionError(f"phase {self.name!r}: give tf, a number or a "
                                         "(lower, upper) pair")
        for label in ("t0", "tf", "duration"):
            as_interval(getattr(self, label), f"phase {self.name!r}: {label}")
        if not isinstance(self.mesh, Mesh):
            raise ProblemDefinitionError(f"phase {self.name!r}: mesh must be a Mesh")

    @property
    def n_x(self) -> int:
        return len(self.states)

    @property
    def n_u(self) -> int:
        return len(self.controls)

    def bounds_vector(self, which: Mapping[str, Bound], names: Sequence[str],
                      base: tuple[np.ndarray, np.ndarray] | None = None):
        lo = np.full(len(names), -INF) if base is None else base[0].copy()
        hi = np.full(len(names), INF) if base is None else base[1].copy()
        for i, n in enumerate(names):
            if n in which:
                a, b = as_interval(which[n], n)
                lo[i], hi[i] = max(lo[i], a), min(hi[i], b)
        if np.any(lo > hi):
            bad = [n for i, n in enumerate(names) if lo[i] > hi[i]]
            raise ProblemDefinitionError(f"phase {self.name!r}: bounds of {', '.join(bad)} "
                                         "leave no feasible value")
        return lo, hi


@dataclass(frozen=True)
class Link:
    """Constraint ``lower <= fn(a, b, p) <= upper`` between the endpoints of two phases."""

    phase_a: str
    phase_b: str
    fn: Callable
    lower: float | Sequence[float] = 0.0
    upper: float | Sequence[float] = 0.0


@dataclass(frozen=True)
class Parameter:
    """A static parameter: a decision variable within [lower, upper], or, given a
    ``value``, fixed: an input of the built NLP rather than a constant in it, so that
    ``solve(..., values={name: v})`` re-solves with another value without building again
    (Dymos's ``opt=False``, cvxpy's Parameter)."""

    name: str
    lower: float = -INF
    upper: float = INF
    guess: float | None = None
    value: float | None = None

    @property
    def fixed(self) -> bool:
        return self.value is not None


@dataclass
class Problem:
    """Phases in order, static parameters and links.

    With ``link_phases=True`` (the default) each phase starts where and when the
    previous one ended: time and every state of the same name are continuous.
    """

    phases: Sequence[Phase]
    parameters: Sequence[Parameter] = ()
    links: Sequence[Link] = ()
    link_phases: bool = True

    def __post_init__(self):
        self.phases, self.parameters = tuple(self.phases), tuple(self.parameters)
        self.links = tuple(self.links)
        if not self.phases:
            raise ProblemDefinitionError("a problem needs at least one phase")
        names = [ph.name for ph in self.phases]
        if len(set(names)) != len(names):
            raise ProblemDefinitionError("phase names must be unique")
        for link in self.links:
            for n in (link.phase_a, link.phase_b):
                if n not in names:
                    raise ProblemDefinitionError(f"link names unknown phase {n!r}")
        names = [par.name for par in self.parameters]
        if len(set(names)) != len(names):
            raise ProblemDefinitionError("parameter names must be unique")
        for par in self.parameters:
            as_interval((par.lower, par.upper), f"parameter {par.name!r}")
            if par.fixed and not np.isfinite(par.value):
                raise ProblemDefinitionError(f"parameter {par.name!r}: value must be finite")

    def fixed_values(self, values: Mapping[str, float] | None = None) -> np.ndarray:
        """The fixed parameters' values in order, ``values`` overriding the problem's."""
        values = dict(values or {})
        fixed = [par for par in self.parameters if par.fixed]
        unknown = set(values) - {par.name for par in fixed}
        if unknown:
            raise ProblemDefinitionError(f"values: {', '.join(sorted(unknown))} is not a fixed "
                                         "parameter of the problem")
        out = np.array([float(values.get(par.name, par.value)) for par in fixed])
        if not np.all(np.isfinite(out)):
            raise ProblemDefinitionError("values: every fixed parameter needs a finite value")
        return out

    def phase_index(self, name: str) -> int:
        return [ph.name for ph in self.phases].index(name)


def as_interval(value: Bound, label: str) -> tuple[float, float]:
    """A number or (lower, upper) pair as an ordered pair of floats."""
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ProblemDefinitionError(f"{label}: a bound is a number or (lower, upper)")
        lo, hi = float(value[0]), float(value[1])
    else:
        lo = hi = float(value)
    if np.isnan(lo) or np.isnan(hi):
        raise ProblemDefinitionError(f"{label}: bound is NaN")
    if lo > hi:
        raise ProblemDefinitionError(f"{label}: lower bound {lo:g} exceeds upper bound {hi:g}")
    return lo, hi
