"""A radar-aware initial path: the shortest grid route that stays stealthy at the quiet aspect.

When the straight warm start runs through base-level coverage for longer than an exposure
may last, the NLP has to move the path a long way, and IPOPT wanders.  A shortest path on
a grid whose cells are blocked where the network Pd of the base RCS (no peaks) exceeds
p_low gives it a feasible start instead.  With a peak-free RCS that still depends on the
aspect (a measured table's broad loud beam) a point's Pd depends on the heading flown
through it, so each of the 16 moves is judged at its own heading: the route may pass a
radar nose- or tail-on where flying abeam would be seen.  Where the world can hide the
aircraft (the horizon, terrain) or altitude changes the slant range enough to matter, the
grid has a few altitude layers, terrain-following above the ground plus min_agl_m, joined
where the climb between neighbouring cells is within the flight-path angle limits: low
under the horizon, behind a ridge, or higher where a gap between radars opens.  Dijkstra
runs in scipy's compiled graph code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from radarplan.inputs.scenario import Scenario
from radarplan.physics.models.aircraft import N_STATE
from radarplan.physics.world import World
from radarplan.planning.stages.formulation import plan_controls
from radarplan.planning.stages.types import Sampled

# Knight moves as well as king moves: 16 directions, so grid paths are not stair-cased.
_MOVES = ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2))
# The heading of each move, then of each reversed: the order of a directional Pd's rows.
MOVE_HEADINGS = np.array([math.atan2(dy, dx) for dx, dy in _MOVES]
                         + [math.atan2(-dy, -dx) for dx, dy in _MOVES])
# A peak-free RCS varying less than this round the circle is judged at one heading.
ISOTROPIC_DB = 0.01
_SMOOTHING_PASSES = 20
# Heights of the layers above the lowest one (m); the start altitude is one more.
_LAYER_OFFSETS_M = (0.0, 400.0, 1200.0, 3000.0)
LAYERED_COUNT = 6   # layers from the lowest to the ceiling, for the corridor search
MARGIN_M = 150e3    # the grid reaches this far round the route's points


@dataclass(frozen=True)
class Grid:
    """Grid points over the route's box on a few altitude layers, the quiet-aspect
    network Pd at each, and the edges between neighbours (16 moves per layer, and to the
    next layer up or down where the climb is within the flight-path angle limits)."""

    xs: np.ndarray
    ys: np.ndarray
    heights: np.ndarray      # (layers, nx, ny)
    pd: np.ndarray           # (layers, nx, ny) network Pd at the quiet aspect
    cell_m: float
    climb: float             # tan of the steepest flight-path angle
    # (16, layers, nx, ny) network Pd flying each move's heading (MOVE_HEADINGS), for a
    # peak-free RCS that depends on the aspect; None when it does not.
    pd_moves: np.ndarray | None = None

    def below(self, limit: float) -> np.ndarray:
        """Where the Pd is at most ``limit``: per point, or per point and move heading."""
        return (self.pd if self.pd_moves is None else self.pd_moves) <= limit

    @property
    def n_cells(self) -> int:
        return self.xs.size * self.ys.size

    def nearest(self, point) -> int:
        """The grid cell (layer 0) nearest a point (x, y)."""
        return _nearest(self.xs, self.ys, point)

    def xyz(self, node: int) -> tuple[float, float, float]:
        cell = node % self.n_cells
        return (float(self.xs[cell // self.ys.size]), float(self.ys[cell % self.ys.size]),
                float(self.heights.flat[node]))

    def edges(self, passable: np.ndarray):
        """The directed edge matrix (3-D lengths) between ``passable`` points (``below``)."""
        return _grid_graph(passable, self.heights, self.cell_m, self.climb)


def grid_of(scenario: Scenario, world: World, cell_m: float = 2000.0,
            margin_m: float = MARGIN_M, layered: bool = False) -> Grid:
    """The grid over the route's box (``margin_m`` round it, over the DEM if any);
    ``layered``: altitude layers even where nothing hides the aircraft (the slant range
    alone opens a gap higher up)."""
    pts = np.array(scenario.route.points_m())
    lo = pts.min(axis=0) - margin_m
    hi = pts.max(axis=0) + margin_m
    if world.terrain is not None:   # the aircraft stays over the DEM
        lo[0], hi[0], lo[1], hi[1] = world.terrain.clip_inside(lo[0], hi[0], lo[1], hi[1])
    xs = np.arange(lo[0], hi[0] + cell_m, cell_m)
    ys = np.arange(lo[1], hi[1] + cell_m, cell_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    heights = _layers(scenario, world, gx, gy, layered)           # (layers, nx, ny)
    state = np.zeros((N_STATE, heights.size))
    state[0] = np.broadcast_to(gx, heights.shape).ravel()
    state[1] = np.broadcast_to(gy, heights.shape).ravel()
    state[2] = heights.ravel()
    state[3] = scenario.uav.speed_min_mps
    quiet = world.quiet_rcs()
    pd_moves = None
    if np.ptp(quiet.dbsm_at(np.arange(0.0, 360.0, 1.0))) < ISOTROPIC_DB:
        pd = world.detect(state, quiet).pd_network.reshape(heights.shape)
    else:
        pd_moves = world.network_pd_headings(state, MOVE_HEADINGS, quiet).reshape(
            (len(MOVE_HEADINGS), *heights.shape))
        pd = pd_moves.min(axis=0)
    climb = math.tan(math.radians(min(scenario.uav.gamma_max_deg, -scenario.uav.gamma_min_deg)))
    return Grid(xs, ys, heights, pd, cell_m, climb, pd_moves)


def start_node(grid: Grid, scenario: Scenario) -> int:
    """The route's start on the grid, on the layer nearest its altitude."""
    cell = grid.nearest(scenario.route.points_m()[0])
    column = grid.heights.reshape(grid.heights.shape[0], -1)[:, cell]
    return cell + int(np.argmin(np.abs(column - scenario.route.start.altitude_m))) * grid.n_cells


def polyline(grid: Grid, nodes: list[int], a, b) -> np.ndarray:
    """The (3, n) smoothed polyline of grid nodes from point ``a`` to point ``b``."""
    poly = np.array([grid.xyz(n) for n in nodes])
    poly[0, :2], poly[-1, :2] = a, b
    for _ in range(_SMOOTHING_PASSES):
        poly[1:-1] = 0.5 * poly[1:-1] + 0.25 * (poly[:-2] + poly[2:])
    return poly.T


def stealth_path(scenario: Scenario, world: World, cell_m: float = 2000.0,
                 margin_m: float = MARGIN_M) -> list[np.ndarray] | None:
    """Per leg, the (3, n) polyline (x, y, h) of the shortest route through grid points
    where the quiet network Pd is at most p_low; None when some leg has no such route."""
    grid = grid_of(scenario, world, cell_m, margin_m)
    graph = grid.edges(grid.below(scenario.game.p_low))
    pts = np.array(scenario.route.points_m())
    layers = grid.heights.shape[0]
    legs = []
    starts = [start_node(grid, scenario)]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        cell_b = grid.nearest(b)
        dist, pred, source = dijkstra(graph, indices=starts,
                                      return_predecessors=True, min_only=True)
        best = min((cell_b + layer * grid.n_cells for layer in range(layers)),
                   key=lambda n: dist[n])
        if not np.isfinite(dist[best]):
            return None
        nodes = [best]
        while nodes[-1] != source[best]:
            nodes.append(int(pred[nodes[-1]]))
        nodes.reverse()
        legs.append(polyline(grid, nodes, a, b))
        starts = [best]   # the next leg climbs on from where this one arrived
    return legs


def _nearest(xs: np.ndarray, ys: np.ndarray, point) -> int:
    return int(np.argmin(np.abs(xs - point[0]))) * ys.size + int(np.argmin(np.abs(ys - point[1])))


def _layers(scenario: Scenario, world: World, gx, gy, layered: bool = False) -> np.ndarray:
    """Altitudes of the grid's layers at each point: one layer at the start altitude
    where nothing can hide the aircraft (a flat Earth, no terrain) unless ``layered``,
    else a few terrain-following ones, the start altitude's among them."""
    u = scenario.uav
    start = scenario.route.start.altitude_m
    if not world.masks and not layered:
        return np.full((1, *gx.shape), start)
    ground = world.ground_m(gx, gy) + (u.min_agl_m if world.terrain is not None else 0.0)
    lowest = np.maximum(ground, u.altitude_min_m) + 0.05 * (u.altitude_max_m - u.altitude_min_m)
    top = u.altitude_max_m - 0.05 * (u.altitude_max_m - u.altitude_min_m)
    if layered:   # evenly up to the ceiling, each within a climb of the next
        return np.stack([lowest + f * np.maximum(top - lowest, 0.0)
                         for f in np.linspace(0.0, 1.0, LAYERED_COUNT)])
    offsets = sorted({*_LAYER_OFFSETS_M, max(start - float(np.median(lowest)), 0.0)})
    return np.stack([np.minimum(lowest + dz, top) for dz in offsets])


def _grid_graph(free: np.ndarray, heights: np.ndarray, cell_m: float, climb: float):
    """Directed edges between free grid points: the 16 moves within a layer and, between
    neighbouring layers, the same moves where the climb is within ``climb`` (tan gamma).
    ``free`` is per point (layers, nx, ny), or per point and move heading (16, layers, nx,
    ny): a move is then free where both its ends are at its own heading."""
    layers, nx, ny = heights.shape
    idx = np.arange(heights.size).reshape(heights.shape)
    flat_h = heights.ravel()
    rows, cols, weights = [], [], []
    for k, (dx, dy) in enumerate(_MOVES):
        ahead = (free[k] if free.ndim == 4 else free).ravel()
        back = (free[k + len(_MOVES)] if free.ndim == 4 else free).ravel()
        sx, tx = (slice(0, nx - dx), slice(dx, nx))
        sy, ty = (slice(0, ny - dy), slice(dy, ny)) if dy >= 0 else (slice(-dy, ny),
                                                                       slice(0, ny + dy))
        run = cell_m * math.hypot(dx, dy)
        for la, lb in [(m, m) for m in range(layers)] + \
                [(m, m + 1) for m in range(layers - 1)] + [(m + 1, m) for m in range(layers - 1)]:
            a, b = idx[la, sx, sy].ravel(), idx[lb, tx, ty].ravel()
            rise = np.abs(flat_h[b] - flat_h[a])
            flyable = rise <= climb * run
            for there, frm, to in ((ahead, a, b), (back, b, a)):
                ok = flyable & there[frm] & there[to]
                rows.append(frm[ok])
                cols.append(to[ok])
                weights.append(np.hypot(run, rise[ok]))
    return coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(heights.size, heights.size)).tocsr()


def sampled(legs: list[np.ndarray], speed_mps: float) -> Sampled:
    """The (x, y, h) polylines flown at one speed, in level unaccelerated flight's
    controls: a path to schedule along and warm-start from."""
    times, states, ends, t0 = [], [], [], 0.0
    for poly in legs:
        seg = np.hypot(*np.diff(poly[:2], axis=1))
        t = t0 + np.concatenate([[0.0], np.cumsum(seg)]) / speed_mps
        heading = np.arctan2(np.diff(poly[1]), np.diff(poly[0]))
        heading = np.append(heading, heading[-1])
        gamma = np.arctan2(np.diff(poly[2]), np.maximum(seg, 1e-9))
        gamma = np.append(gamma, gamma[-1])
        x = np.vstack([poly[0], poly[1], poly[2], np.full(t.size, speed_mps), heading, gamma])
        times.append(t if not times else t[1:])
        states.append(x if not states else x[:, 1:])
        t0 = t[-1]
        ends.append(t0)
    x = np.hstack(states)
    x[4] = np.unwrap(x[4])
    t = np.concatenate(times)
    level = np.vstack([np.zeros_like(t), np.zeros_like(t), np.ones_like(t)])
    return Sampled(t, x, plan_controls(level), ends)
