"""A radar-aware initial path: the shortest grid route that stays stealthy at the quiet aspect.

When the straight warm start runs through base-level coverage for longer than an exposure
may last, the NLP has to move the path a long way, and IPOPT wanders.  A shortest path on
a grid whose cells are blocked where the network Pd of the base RCS (no peaks) exceeds
p_low gives it a feasible start instead.  Dijkstra runs in scipy's compiled graph code.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from radarplan.models.aircraft import N_STATE
from radarplan.models.rcs import quiet_rcs
from radarplan.scenario import Scenario
from radarplan.world import World

# Knight moves as well as king moves: 16 directions, so grid paths are not stair-cased.
_MOVES = ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2))
_SMOOTHING_PASSES = 20


def stealth_path(scenario: Scenario, world: World, cell_m: float = 2000.0,
                 margin_m: float = 150e3) -> list[np.ndarray] | None:
    """Per leg, the (2, n) polyline of the shortest route through cells where the quiet
    network Pd is at most p_low; None when some leg has no such route."""
    pts = np.array(scenario.route.points_m())
    xs = np.arange(pts[:, 0].min() - margin_m, pts[:, 0].max() + margin_m + cell_m, cell_m)
    ys = np.arange(pts[:, 1].min() - margin_m, pts[:, 1].max() + margin_m + cell_m, cell_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    state = np.zeros((N_STATE, gx.size))
    state[0], state[1] = gx.ravel(), gy.ravel()
    state[2] = scenario.route.start.altitude_m
    state[3] = scenario.uav.speed_min_mps
    free = world.detect(state, quiet_rcs(world.rcs)).pd_network <= scenario.game.p_low
    graph = _grid_graph(free.reshape(gx.shape), cell_m)
    ny = ys.size
    legs = []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        ia = int(np.argmin(np.abs(xs - a[0]))) * ny + int(np.argmin(np.abs(ys - a[1])))
        ib = int(np.argmin(np.abs(xs - b[0]))) * ny + int(np.argmin(np.abs(ys - b[1])))
        dist, pred = dijkstra(graph, directed=False, indices=ia, return_predecessors=True)
        if not np.isfinite(dist[ib]):
            return None
        cells = [ib]
        while cells[-1] != ia:
            cells.append(int(pred[cells[-1]]))
        poly = np.array([[xs[c // ny], ys[c % ny]] for c in reversed(cells)])
        poly[0], poly[-1] = a, b
        for _ in range(_SMOOTHING_PASSES):
            poly[1:-1] = 0.5 * poly[1:-1] + 0.25 * (poly[:-2] + poly[2:])
        legs.append(poly.T)
    return legs


def _grid_graph(free: np.ndarray, cell_m: float):
    nx, ny = free.shape
    idx = np.arange(free.size).reshape(free.shape)
    rows, cols, weights = [], [], []
    for dx, dy in _MOVES:
        sx, tx = (slice(0, nx - dx), slice(dx, nx))
        sy, ty = (slice(0, ny - dy), slice(dy, ny)) if dy >= 0 else (slice(-dy, ny),
                                                                       slice(0, ny + dy))
        a, b = idx[sx, sy].ravel(), idx[tx, ty].ravel()
        ok = free.ravel()[a] & free.ravel()[b]
        rows.append(a[ok])
        cols.append(b[ok])
        weights.append(np.full(int(ok.sum()), cell_m * np.hypot(dx, dy)))
    return coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(free.size, free.size)).tocsr()


def sampled(legs: list[np.ndarray], altitude_m: float, speed_mps: float):
    """Times, states and leg end times of flying the polylines level at one speed."""
    times, states, ends, t0 = [], [], [], 0.0
    for poly in legs:
        seg = np.hypot(*np.diff(poly, axis=1))
        t = t0 + np.concatenate([[0.0], np.cumsum(seg)]) / speed_mps
        heading = np.arctan2(np.diff(poly[1]), np.diff(poly[0]))
        heading = np.append(heading, heading[-1])
        x = np.vstack([poly[0], poly[1], np.full(t.size, altitude_m), np.full(t.size, speed_mps),
                       heading, np.zeros(t.size)])
        times.append(t if not times else t[1:])
        states.append(x if not states else x[:, 1:])
        t0 = t[-1]
        ends.append(t0)
    x = np.hstack(states)
    x[4] = np.unwrap(x[4])
    return np.concatenate(times), x, ends
