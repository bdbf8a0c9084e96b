"""Corridors that know the radar game: a resource-constrained shortest path on the grid.

The stealthy grid route (``corridor.stealth_path``) never enters quiet-aspect coverage, so
it goes round a whole air defence where a short exposure would cut across.  Here a route
may cross coverage, as the game allows: a track lasts from its first detection to its
last (detections less than t_loss apart are one track) and at most t_exposure, and the
next track starts no sooner than t_loss after the previous one ended.

Label-setting (A* over labels rather than nodes): a label is a node with the age of
the track being held (time since its first detection) and the gap since the last
detection, or no track at all.  While a track is held the aircraft is timed at its top
speed (the most ground a track allows and the most pessimistic gap), so every corridor
found is flyable at the speed bounds.  A label dominates another at the same node when it
costs no more, holds a track no older and a gap no shorter (no track beats any track),
to within ``TIME_STEP_S``, which keeps the labels few where a route may loiter.
The cost of a second flown at a node (``rate``) is the objective's per second there at
cruise speed: the time term, the fuel term at that node's altitude and, outside coverage,
the stealth-Pd term at its quiet-aspect Pd; a track costs ``exposure_cost_s`` more
seconds.  So the corridors are ranked as the NLP's objective would rank them, not by
length alone: a corridor hugging coverage at Pd near p_low pays for it.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
from scipy.sparse.csgraph import dijkstra

from radarplan.inputs import objective
from radarplan.inputs.scenario import Scenario
from radarplan.physics.models.aircraft import N_STATE
from radarplan.physics.models.numeric import evaluate
from radarplan.physics.world import World
from radarplan.planning.stages.corridor import MARGIN_M, Grid, grid_of, polyline, start_node
from radarplan.planning.stages.formulation import references

FREE = -1.0           # the age of "no track held"
MAX_GRID_POINTS = 20_000   # per layer: the cell grows with the route's box beyond this
TIME_STEP_S = 2.0     # ages and gaps are compared on this step, so labels stay few


@dataclass(frozen=True)
class Rules:
    t_exposure_s: float
    t_loss_s: float
    speed_max_mps: float
    cruise_mps: float
    exposure_cost_s: float = 0.0


@dataclass
class Corridor:
    """One route found: its grid nodes, per leg smoothed (x, y, h) polylines (a warm
    start), cost, length along the nodes, and its tracks as (first, last) detection
    times at top speed from its start."""

    nodes: list[int]
    legs: list[np.ndarray]
    cost: float
    length_m: float
    tracks: list[tuple[float, float]] = field(default_factory=list)

    @property
    def exposures(self) -> int:
        return len(self.tracks)


def search(grid: Grid, graph, starts: list[int], goals: list[int], covered: np.ndarray,
           rules: Rules, initial: tuple[float, float] = (FREE, math.inf),
           rate: np.ndarray | None = None) -> tuple[list[int], float, tuple]:
    """The cheapest node sequence along ``graph`` (``Grid.edges``) from one of ``starts``
    to one of ``goals`` that keeps the track rules in ``covered`` points; its cost and the
    (age, gap) it arrives with.  Empty when none exists.  ``rate``: the cost of a second
    flown at each node (None: 1, the cost is the flight time at cruise speed)."""
    indptr, indices, lengths = graph.indptr, graph.indices, graph.data
    flat_cov = covered.ravel()
    rate = np.ones(flat_cov.size) if rate is None else np.asarray(rate, float).ravel()
    goal_set = set(goals)
    # A*: the grid distance to the goal with coverage ignored, at cruise speed and the
    # lowest rate, never overestimates the cost.
    to_goal = dijkstra(graph.T, indices=goals, min_only=True) / rules.cruise_mps * rate.min()
    labels: list[tuple[int, float, float, int]] = []   # node, age, gap, parent label
    kept: dict[int, list[tuple[float, float, float]]] = {}
    heap = []
    settled = np.full(grid.pd.size, math.inf)   # cheapest free label pushed, per node
    for s in starts:
        age, gap = _enter(initial, flat_cov[s], 0.0, rules)
        labels.append((s, age, gap, -1))
        heapq.heappush(heap, (to_goal[s], 0.0, len(labels) - 1))
    while heap:
        _, cost, k = heapq.heappop(heap)
        node, age, gap, _ = labels[k]
        if not _keep(kept.setdefault(node, []), cost, age, gap):
            continue
        if node in goal_set:
            return _nodes(labels, k), cost, (age, gap)
        for j in range(indptr[node], indptr[node + 1]):
            nb, length = int(indices[j]), float(lengths[j])
            state = _enter((age, gap), flat_cov[nb], length, rules)
            if state is None:
                continue
            step = length / rules.cruise_mps * 0.5 * (rate[node] + rate[nb])
            if state[0] != FREE and age == FREE:
                step += rules.exposure_cost_s * rate[nb]
            if state[0] == FREE and state[1] >= rules.t_loss_s:
                # No track and free to start one: only a cheaper such label is worth a push.
                if cost + step >= settled[nb]:
                    continue
                settled[nb] = cost + step
            labels.append((nb, *state, k))
            heapq.heappush(heap, (cost + step + to_goal[nb], cost + step, len(labels) - 1))
    return [], math.inf, initial


def _enter(state: tuple[float, float], covered: bool, length: float, rules: Rules):
    """The (age, gap) after flying ``length`` into a node; None if a track breaks."""
    age, gap = state
    dt = length / rules.speed_max_mps
    if covered:
        if age == FREE:
            if gap < rules.t_loss_s:
                return None          # too soon after the last track ended
            age = dt
        else:
            age += dt
        if age > rules.t_exposure_s:
            return None
        return age, 0.0
    if age == FREE:
        return FREE, min(gap + dt, rules.t_loss_s) if math.isfinite(gap) else gap
    gap += dt
    if gap >= rules.t_loss_s:        # the radars have lost the aircraft: the track ended
        return FREE, rules.t_loss_s
    return age + dt, gap


def _keep(kept: list, cost: float, age: float, gap: float) -> bool:
    """Record the label unless one already kept at its node dominates it (to within
    TIME_STEP_S: a label barely younger is not kept beside a cheaper one, which may
    lose a route but never lets one break a rule, the values being exact)."""
    for c, a, g in kept:
        if c <= cost and _no_worse(a, g, age, gap):
            return False
    kept.append((cost, age, gap))
    return True


def _no_worse(a: float, g: float, age: float, gap: float) -> bool:
    if a == FREE:
        return age != FREE or g >= gap - TIME_STEP_S
    return age != FREE and a <= age + TIME_STEP_S and g >= gap - TIME_STEP_S


def _nodes(labels, k: int) -> list[int]:
    out = []
    while k >= 0:
        out.append(labels[k][0])
        k = labels[k][3]
    return out[::-1]


def corridors(grid: Grid, points_m: list, start: int, p_low: float, p_high: float,
              rules: Rules, count: int = 3, buffer_m: float = 10e3,
              rate: np.ndarray | None = None) -> list[Corridor]:
    """Up to ``count`` distinct corridors along the route's points, best first (by
    ``search``'s cost with ``rate``): each next one may not come within ``buffer_m`` of
    those found before (but near the route points), so it passes the radars another way."""
    covered = grid.pd > p_low
    passable = grid.below(p_high)
    cells_xy = np.stack(np.meshgrid(grid.xs, grid.ys, indexing="ij"), axis=-1).reshape(-1, 2)
    near_points = np.zeros(grid.n_cells, bool)
    for p in points_m:
        near_points |= np.hypot(*(cells_xy - np.asarray(p)).T) <= 1.5 * buffer_m
    found: list[Corridor] = []
    blocked_cells = np.zeros(grid.n_cells, bool)
    layers = grid.heights.shape[0]
    for _ in range(count):
        blocked = np.broadcast_to(blocked_cells & ~near_points,
                                  (layers, grid.n_cells)).reshape(grid.pd.shape)
        route = _along(grid, grid.edges(passable & ~blocked), points_m, start, covered,
                       rules, rate)
        if route is None:
            break
        found.append(route)
        xy = np.array([grid.xyz(n)[:2] for n in route.nodes])
        for chunk in np.array_split(xy, max(1, len(xy) // 64)):
            d = np.hypot(cells_xy[:, None, 0] - chunk[None, :, 0],
                         cells_xy[:, None, 1] - chunk[None, :, 1])
            blocked_cells |= (d <= buffer_m).any(axis=1)
    return found


def _along(grid: Grid, graph, points_m: list, start: int, covered, rules: Rules,
           rate: np.ndarray | None) -> Corridor | None:
    """The route leg by leg, each leg starting in the state the last one arrived in."""
    layers = grid.heights.shape[0]
    starts, state = [start], (FREE, math.inf)
    nodes_all, legs, cost = [], [], 0.0
    for a, b in zip(points_m[:-1], points_m[1:], strict=True):
        cell = grid.nearest(b)
        nodes, leg_cost, state = search(grid, graph, starts,
                                        [cell + k * grid.n_cells for k in range(layers)],
                                        covered, rules, state, rate)
        if not nodes:
            return None
        cost += leg_cost
        legs.append(polyline(grid, nodes, a, b))
        nodes_all += nodes if not nodes_all else nodes[1:]
        starts = [nodes[-1]]
    # Measured on the nodes, as the rules were: the smoothed polylines cut corners (a
    # loiter that lets a track drop among them).
    length = sum(math.dist(grid.xyz(a), grid.xyz(b)) for a, b in
                 zip(nodes_all[:-1], nodes_all[1:], strict=True))
    return Corridor(nodes_all, legs, cost, length,
                    _tracks(grid, nodes_all, covered, rules))


def _tracks(grid: Grid, nodes: list[int], covered, rules: Rules) -> list[tuple[float, float]]:
    """The covered stretches of a node sequence, timed at top speed from its start."""
    flat = covered.ravel()
    t, out = 0.0, []
    for prev, node in zip(nodes[:-1], nodes[1:], strict=True):
        t += math.dist(grid.xyz(prev), grid.xyz(node)) / rules.speed_max_mps
        if flat[node]:
            if out and t - out[-1][1] < rules.t_loss_s:
                out[-1] = (out[-1][0], t)
            else:
                out.append((t, t))
    return out


def objective_rate(scenario: Scenario, world: World, grid: Grid, weights: dict[str, float],
                   cruise_mps: float, mission_s: float | None = None) -> np.ndarray:
    """The objective's cost per second flown at each grid node at cruise speed, in level
    flight, normalised as the NLP's terms are.  The mean stealth-phase Pd is taken as a
    time average over ``mission_s`` (the straight route's time when None): the objective
    averages per phase, over the mission's own time, and this is the additive part of it.
    Covered nodes are flown in exposures, which that term leaves out."""
    refs = references(scenario, world)
    mission_s = refs.time_s if mission_s is None else mission_s
    heights = grid.heights.ravel()
    state = np.zeros((N_STATE, heights.size))
    state[2], state[3] = heights, cruise_mps
    flow = evaluate(world.fuel.function(), state, [0.0, 0.0, 1.0])[0]
    pd = np.where(grid.pd.ravel() > scenario.game.p_low, 0.0, grid.pd.ravel())
    here = SimpleNamespace(fuel_flow_kgps=flow, pd=pd)
    return objective.rate_per_second(weights, here, refs, mission_s) + np.zeros_like(pd)


def find(scenario: Scenario, world: World, count: int,
         weights: dict[str, float] | None = None) -> list[Corridor]:
    """Up to ``count`` distinct corridors of ``scenario``, best first by the objective
    ``weights`` estimated along them (the scenario's when None)."""
    pts = np.array(scenario.route.points_m())
    span = pts.max(axis=0) - pts.min(axis=0) + 2 * MARGIN_M
    cell = max(2000.0, math.sqrt(span[0] * span[1] / MAX_GRID_POINTS))
    grid = grid_of(scenario, world, cell, layered=True)
    u, game = scenario.uav, scenario.game
    rules = Rules(game.t_exposure_s, game.t_loss_s, u.speed_max_mps,
                  0.5 * (u.speed_min_mps + u.speed_max_mps), exposure_cost_s=game.t_exposure_s)
    weights = weights or scenario.objective.resolved()
    start, buffer_m = start_node(grid, scenario), max(10e3, 5 * cell)
    mission_s = None
    if weights.get(objective.PD_TERM, 0.0):
        # The mean Pd is over the mission's time, which the fastest corridor estimates.
        fastest = corridors(grid, list(pts), start, game.p_low, game.p_high, rules, 1)
        mission_s = fastest[0].cost if fastest else None
    rate = objective_rate(scenario, world, grid, weights, rules.cruise_mps, mission_s)
    return corridors(grid, list(pts), start, game.p_low, game.p_high, rules, count,
                     buffer_m=buffer_m, rate=rate)
