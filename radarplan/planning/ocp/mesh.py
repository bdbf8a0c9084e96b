"""A-posteriori error estimate per mesh interval and hp mesh refinement.

The estimate compares the collocation state polynomial with the integral of the
dynamics evaluated along the interpolated state and control, on a grid finer than the
collocation nodes (Patterson, Hager and Rao's relative error, with Gauss quadrature in
place of the integration matrix):
``e = max |X(s) - X(-1) - int_{-1}^{s} f(X, U) dt| / (1 + max |X|)``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from radarplan.planning.ocp.nodes import lg_nodes
from radarplan.planning.ocp.problem import Mesh, Problem
from radarplan.planning.ocp.solution import PhaseSolution

_QUAD_POINTS = 8


@dataclass(frozen=True)
class Refinement:
    """Refine until every interval's relative error is below ``tolerance``."""

    tolerance: float = 1e-6
    max_rounds: int = 5
    min_nodes: int = 4
    max_nodes: int = 14

    def __post_init__(self):
        if not (self.tolerance > 0 and self.max_rounds >= 0 and
                1 <= self.min_nodes <= self.max_nodes):
            raise ValueError("refinement needs tolerance > 0, max_rounds >= 0 and "
                             "1 <= min_nodes <= max_nodes")


def interval_errors(sol: PhaseSolution, node_fn, p: np.ndarray) -> np.ndarray:
    """Relative error estimate of every interval of one phase."""
    lay = sol.layout
    h = (sol.tf - sol.t0) / 2.0
    gq, gw = lg_nodes(_QUAD_POINTS)
    grids, quad_t, quad_w = [], [], []
    for iv in lay.intervals:
        grid = np.concatenate([[-1.0], lg_nodes(iv.n + 2)[0], [1.0]])
        grids.append(grid)
        a, b = grid[:-1], grid[1:]
        local = (a[:, None] + (gq[None, :] + 1.0) * (b - a)[:, None] / 2.0).ravel()
        quad_t.append(_local_to_time(sol, iv, local))
        quad_w.append((gw[None, :] * (b - a)[:, None] / 2.0).ravel() * iv.length / 2.0 * h)
    t_all = np.concatenate(quad_t)
    rates = _rates(sol, node_fn, p, t_all)
    errors = np.empty(len(lay.intervals))
    start = 0
    for k, iv in enumerate(lay.intervals):
        grid = grids[k]
        n = (grid.size - 1) * _QUAD_POINTS
        f = rates[:, start:start + n] * quad_w[k][None, :]
        start += n
        increments = f.reshape(f.shape[0], grid.size - 1, _QUAD_POINTS).sum(axis=2)
        x_grid = sol.state(_local_to_time(sol, iv, grid))
        integrated = x_grid[:, :1] + np.concatenate(
            [np.zeros((f.shape[0], 1)), np.cumsum(increments, axis=1)], axis=1)
        scale = 1.0 + np.max(np.abs(x_grid), axis=1, keepdims=True)
        errors[k] = float(np.max(np.abs(integrated - x_grid) / scale))
    return errors


def _local_to_time(sol: PhaseSolution, iv, local: np.ndarray) -> np.ndarray:
    tau = iv.to_phase_tau(local)
    return sol.t0 + (tau + 1.0) * (sol.tf - sol.t0) / 2.0


def _rates(sol: PhaseSolution, node_fn, p: np.ndarray, t: np.ndarray) -> np.ndarray:
    x, u = sol.state(t), sol.control(t)
    pm = np.repeat(np.asarray(p, dtype=float).reshape(-1, 1), t.size, axis=1)
    return np.asarray(node_fn(x, u, t[None, :], pm)[0])


def refine_mesh(mesh: Mesh, errors: np.ndarray, rule: Refinement) -> Mesh:
    """Raise the degree of, or split, each interval whose error exceeds the tolerance."""
    nodes, breaks = [], [mesh.breaks[0]]
    for k, n in enumerate(mesh.nodes):
        a, b = mesh.breaks[k], mesh.breaks[k + 1]
        e = errors[k]
        if e <= rule.tolerance:
            nodes.append(n)
            breaks.append(b)
            continue
        extra = max(1, math.ceil(math.log10(e / rule.tolerance) / math.log10(max(n, 2))))
        if n + extra <= rule.max_nodes:
            nodes.append(n + extra)
            breaks.append(b)
        else:
            pieces = max(2, math.ceil((n + extra) / rule.min_nodes))
            cuts = np.linspace(a, b, pieces + 1)[1:]
            nodes.extend([rule.min_nodes] * pieces)
            breaks.extend(cuts.tolist())
    breaks[-1] = 1.0
    return Mesh(tuple(nodes), tuple(breaks))


def refine_problem(problem: Problem, result, rule: Refinement,
                   halve: Mapping[str, Sequence[float]] | None = None) -> Problem | None:
    """The problem on the meshes ``rule`` asks for after ``result`` (intervals whose
    error estimate exceeds the tolerance get more nodes or are split), with the intervals
    holding the times in ``halve`` (phase name -> times) cut in two as well; None when
    no mesh changes."""
    errors = result.interval_errors()
    phases, changed = [], False
    for ph, sol in zip(problem.phases, result.phases, strict=True):
        mesh = refine_mesh(ph.mesh, errors[ph.name], rule)
        times = (halve or {}).get(ph.name, ())
        if times:
            span = sol.tf - sol.t0
            mesh = mesh.halved_where([(t - sol.t0) / span for t in times] if span > 0 else [])
        changed |= mesh != ph.mesh
        phases.append(dataclasses.replace(ph, mesh=mesh))
    return dataclasses.replace(problem, phases=tuple(phases)) if changed else None


def mesh_within(intervals: Sequence[tuple[float, float, int]], lo: float, hi: float,
                fallback: Mesh, shortest: float = 0.01) -> Mesh:
    """The mesh of a phase spanning [``lo``, ``hi``] cut where ``intervals`` (absolute
    ``(start, end, nodes)`` of another mesh over the same time) break, each piece with
    its interval's nodes: a solution moved onto it keeps the kinks at its breaks.  Pieces
    under ``shortest`` of the span join their neighbour; ``fallback`` when none overlaps."""
    span = hi - lo
    pieces = [(max(a, lo), min(b, hi), n) for a, b, n in intervals if b > lo and a < hi]
    if span <= 0 or not pieces:
        return fallback
    breaks, nodes = [0.0], []
    for _, b, n in pieces:
        end = (b - lo) / span
        if nodes and (end - breaks[-1] < shortest or breaks[-1] < shortest):
            breaks[-1], nodes[-1] = end, max(nodes[-1], n)   # a sliver joins its neighbour
        else:
            breaks.append(end)
            nodes.append(n)
    breaks[-1] = 1.0
    return Mesh(tuple(nodes), tuple(breaks))
