"""The radar game as a multi-phase optimal control problem on top of ``radarplan.planning.ocp``.

Phases follow the schedule: per route leg, an alternation of ``stealth`` (network Pd at
most p_low, aspect kept in one quiet sector for each radar that a peak would reach) and
``exposure`` (Pd at most p_high, at most t_exposure long) phases; ``free`` phases carry
no radar rule (the no-rules solve, and ``--no-radar-rules``).  The last phase of each
leg ends on the leg's waypoint.

The objective is Eq. (10)-(11) on the normalised terms of ``radarplan.inputs.objective``::

    J = w_time T / T_ref + w_stealth_pd P_mean / p_low + w_fuel M / M_ref

with T_ref the straight route flown at the middle of the speed range, M_ref the fuel
of that flight at the start altitude, and P_mean the mean over stealth phases of each
phase's time-averaged network Pd.  Each term is about 1 for a reasonable plan whatever
the route's length, so a preset means the same on a 90 km and a 900 km scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from radarplan.inputs import objective
from radarplan.inputs.scenario import MIN_EXPOSURE_S, PhaseKind, Scenario, flight_box_m
from radarplan.physics.models.aircraft import G0, STATE_NAMES, dynamics
from radarplan.physics.models.numeric import evaluate
from radarplan.physics.models.rcs import RcsModel
from radarplan.physics.reach import NEGLIGIBLE_PD_FRACTION
from radarplan.physics.world import RADAR_FIELDS, World
from radarplan.planning import ocp
from radarplan.planning.stages.types import PhasePlan, Schedule, Sector

# The stealth phases' network-Pd path constraint (not the objective's stealth term).
PD_LIMIT = "pd_limit"
# The lateral load factor is split into its positive and negative parts, so that the
# |turn rate| of the fuel model is the exact, smooth sum (g/v cos gamma)(n_y+ + n_y-)
# rather than a smoothed absolute value, whose kink at straight flight stalls IPOPT.
PLAN_CONTROLS = ("n_x", "n_y_pos", "n_y_neg", "n_h")
BOUND_MARGIN = 0.01
# A plan that rides Pd = p_low exactly at the nodes pokes above it between them, and every
# such blip is an exposure breaking the t_loss rule: stealth phases aim 2 % lower.
PD_MARGIN = 0.02
MAX_STRETCH = 2.0  # a stealth phase may last up to this many times its mesh's interval_s
# A radar that never reaches this fraction of p_low stays out of the NLP (the fraction of
# p_low by which dropped radars may move the network Pd, as site pruning uses it).
PRUNE_FRACTION = NEGLIGIBLE_PD_FRACTION


def aircraft_controls(u):
    """[n_x, n_y+, n_y-, n_h] -> [n_x, n_y, n_h] (CasADi or numpy rows)."""
    if isinstance(u, np.ndarray):
        return np.vstack([u[0], u[1] - u[2], u[3]])
    return ca.vertcat(u[0], u[1] - u[2], u[3])


def plan_controls(u3: np.ndarray) -> np.ndarray:
    """[n_x, n_y, n_h] rows -> the split form."""
    return np.vstack([u3[0], np.maximum(u3[1], 0.0), np.maximum(-u3[1], 0.0), u3[2]])


@dataclass(frozen=True)
class References:
    time_s: float
    fuel_kg: float
    p: float
    route_m: float


def references(scenario: Scenario, world: World) -> References:
    route = scenario.route.length_m()
    v_mid = 0.5 * (scenario.uav.speed_min_mps + scenario.uav.speed_max_mps)
    t_ref = route / v_mid
    state = [0, 0, scenario.route.start.altitude_m, v_mid, 0, 0]
    rate = float(evaluate(world.fuel.function(), state, [0.0, 0.0, 1.0])[0][0])
    return References(t_ref, rate * t_ref, scenario.game.p_low, route)


def max_mission_time_s(scenario: Scenario) -> float:
    if scenario.route.max_duration_s is not None:
        return scenario.route.max_duration_s
    return 3.0 * scenario.route.length_m() / scenario.uav.speed_min_mps + 600.0


def state_bounds(scenario: Scenario) -> dict[str, tuple[float, float]]:
    """State bounds of the NLP: the aircraft's, pulled in by BOUND_MARGIN of each range,
    since collocation holds them only at the nodes and the flown path strays a little."""
    u = scenario.uav
    start = scenario.route.start
    # Values the scenario fixes (a route point's altitude, the start's speed and angle)
    # lie within the aircraft's limits but may lie inside the margin: the pulled-in bound
    # stops at them, or the NLP would have no feasible start.
    fixed = {"h": [p.altitude_m for p in scenario.route.points() if p.altitude_m is not None],
             "v": [start.speed_mps] if start.speed_mps is not None else [],
             "gamma": [math.radians(start.gamma_deg)] if start.gamma_deg is not None else []}

    def inner(lo, hi, name):
        d = BOUND_MARGIN * (hi - lo)
        return min([lo + d, *fixed[name]]), max([hi - d, *fixed[name]])

    x_lo, x_hi, y_lo, y_hi = flight_box_m(scenario)
    terrain = scenario.world.terrain
    if terrain is not None and terrain.grid is not None:
        x_lo, x_hi, y_lo, y_hi = terrain.grid.clip_inside(x_lo, x_hi, y_lo, y_hi)
    return {
        "x": (x_lo, x_hi),
        "y": (y_lo, y_hi),
        "h": inner(u.altitude_min_m, u.altitude_max_m, "h"),
        "v": inner(u.speed_min_mps, u.speed_max_mps, "v"),
        "gamma": inner(math.radians(u.gamma_min_deg), math.radians(u.gamma_max_deg), "gamma"),
    }


def radars_in_reach(scenario: Scenario, world: World) -> frozenset[int]:
    """The radars the NLP models: those that could see the aircraft anywhere inside its
    state bounds with Pd above PRUNE_FRACTION p_low at the loudest aspect.  The rest
    change nothing the NLP could act on; the verifier still counts every radar."""
    xb = state_bounds(scenario)
    u = scenario.uav
    return world.within_reach((*xb["x"], *xb["y"]), (u.altitude_min_m, u.altitude_max_m),
                              PRUNE_FRACTION * scenario.game.p_low)


def control_bounds(scenario: Scenario) -> dict[str, tuple[float, float]]:
    u = scenario.uav
    return {"n_x": (u.n_x_min, u.n_x_max), "n_y_pos": (0.0, max(u.n_y_max, 0.0)),
            "n_y_neg": (0.0, max(-u.n_y_min, 0.0)), "n_h": (u.n_h_min, u.n_h_max)}


class _Models:
    """What objective integrands may ask of the physics at a node (radarplan.inputs.objective),
    the radars' constants read from the NLP's parameters ``p`` (see ``at``)."""

    def __init__(self, world: World, rcs: RcsModel | None, active: frozenset[int], p=None):
        self.world, self.rcs, self.active, self.p = world, rcs, active, p

    def at(self, p) -> _Models:
        return _Models(self.world, self.rcs, self.active, p)

    def detect(self, x):
        return self.world.detect(x, self.rcs, self.active,
                                 self.p[:len(RADAR_FIELDS) * len(self.world.radars)])

    def pd(self, x):
        return self.detect(x).pd_network

    def fuel_rate(self, x, u):
        # Exact |turn rate| from the split lateral load factor (see PLAN_CONTROLS).
        abs_turn = G0 * (u[1] + u[2]) / (x[3] * ca.cos(x[5]))
        return self.world.fuel.rate_kg_per_s(x, aircraft_controls(u), G0,
                                             abs_turn_rate=abs_turn)


def parameters(world: World, weights: dict[str, float]) -> list[ocp.Parameter]:
    """The NLP's fixed parameters: every radar's ``RADAR_FIELDS``, then every objective
    term's weight.  Values, not constants in the graph, so that an NLP built for one
    scenario is re-solved for another that differs in them (a moved or stronger radar,
    other weights) with no build (``ocp.SolverCache``)."""
    n = len(RADAR_FIELDS)
    return [ocp.Parameter(f"radar{k // n + 1}_{RADAR_FIELDS[k % n]}", value=float(v))
            for k, v in enumerate(world.radar_values())] + \
        [ocp.Parameter(weight_parameter(name), value=float(weights.get(name, 0.0)))
         for name in objective.TERMS]


def weight_parameter(term: str) -> str:
    """The NLP parameter holding an objective term's weight."""
    return f"weight_{term}"


def build_problem(scenario: Scenario, world: World, schedule: Schedule, *,
                  weights: dict[str, float], refs: References,
                  rcs: RcsModel | None = None, p_low: float | None = None,
                  interval_s: float = 60.0, regularisation: float = 1e-2,
                  end_windows: list[tuple[float, float]] | None = None,
                  lead_in_s: float = 0.0) -> ocp.Problem:
    """The OCP of one schedule.  ``rcs`` and ``p_low`` override the scenario's (the
    stealth-route solve uses a peak-free RCS, continuation solves a relaxed level);
    ``end_windows`` bound each phase's end time (to hold a schedule's shape while its
    path is reshaped).  Radars and weights enter as fixed parameters (``parameters``).
    ``lead_in_s``: the stealth period the plan starts in lasts at least this long when
    an exposure follows it (a re-plan in flight, ``lead_in_s`` after t_loss since the
    last detection ended, must not let a radar hold its track)."""
    game = scenario.game
    p_low = game.p_low if p_low is None else p_low
    models = _Models(world, rcs, radars_in_reach(scenario, world))
    counted = (PhaseKind.STEALTH, PhaseKind.FREE)
    n_pd = max(1, sum(ph.kind in counted for ph in schedule.phases))
    points = scenario.route.points()
    t_max = max_mission_time_s(scenario)
    names = schedule.names()
    last_of_leg = {ph.leg: i for i, ph in enumerate(schedule.phases)}
    xb, ub = state_bounds(scenario), control_bounds(scenario)
    runs = schedule.stealth_runs()
    single_interior = {i for i, j, interior in runs if interior and i == j}
    integrated = [objective.TERMS[n] for n in objective.integrand_names()]

    def rates(x, u, t, p):
        return dynamics(x, aircraft_controls(u), G0)

    def integrands(x, u, t, p):
        return ca.vertcat(*(term.integrand(x, u, models.at(p)) for term in integrated))

    def network_pd(x, u, t, p):
        return models.at(p).pd(x)

    # A small control-effort term picks one plan among near-equal ones (singular arcs of
    # the load-factor model) and keeps the controls smooth enough to re-interpolate.
    span = [ub[n][1] - ub[n][0] for n in PLAN_CONTROLS]
    trim = (0.0, 0.0, 0.0, 1.0)

    def effort(x, u, t, p):
        return regularisation / refs.time_s * sum(
            ((u[k] - trim[k]) / span[k]) ** 2 for k in range(4) if span[k] > 0)

    phases = []
    for i, plan in enumerate(schedule.phases):
        initial = _start_conditions(scenario) if i == 0 else {}
        final = _leg_end_conditions(scenario, plan.leg) if last_of_leg[plan.leg] == i else {}
        intervals, duration = _timing(scenario, plan, i in single_interior, interval_s, t_max)
        path = _path_constraints(plan, models, game, p_low, network_pd) + \
            _terrain_clearance(scenario, world)
        role = objective.PhaseRole(is_last=i == len(schedule.phases) - 1,
                                   counts_pd=plan.kind in counted, n_pd_phases=n_pd)
        phases.append(ocp.Phase(
            names[i], STATE_NAMES, PLAN_CONTROLS, rates,
            state_bounds=xb, control_bounds=ub, initial=initial, final=final,
            t0=0.0 if i == 0 else (0.0, t_max),
            tf=_end_window(end_windows, i, t_max, points[plan.leg + 1].arrival_max_s
                           if last_of_leg[plan.leg] == i else None), duration=duration,
            integrals=integrands, path=path, lagrange=effort,
            mayer=_mayer(role, refs, len(world.radar_values())),
            mesh=ocp.Mesh.uniform(intervals, scenario.solver.nodes_per_phase)))
    links = []
    for i, j, interior in runs:
        if interior and i != j:
            links.append(ocp.Link(names[i], names[j], lambda a, b, p: b.tf - a.t0,
                                  game.t_loss_s, np.inf))
        elif i == 0 and lead_in_s > 0 and j + 1 < len(schedule.phases):
            links.append(ocp.Link(names[i], names[j], lambda a, b, p: b.tf - a.t0,
                                  lead_in_s, np.inf))
    return ocp.Problem(phases, parameters=parameters(world, weights), links=links)


def _start_conditions(scenario: Scenario) -> dict[str, float]:
    start = scenario.route.start
    x, y = scenario.route.points_m()[0]
    initial = {"x": x, "y": y, "h": start.altitude_m}
    if start.speed_mps is not None:
        initial["v"] = start.speed_mps
    if start.heading_deg is not None:
        initial["heading"] = math.radians(start.heading_deg)
    if start.gamma_deg is not None:
        initial["gamma"] = math.radians(start.gamma_deg)
    return initial


def _leg_end_conditions(scenario: Scenario, leg: int) -> dict[str, float]:
    target = scenario.route.points()[leg + 1]
    x, y = scenario.route.points_m()[leg + 1]
    final = {"x": x, "y": y}
    if target.altitude_m is not None:
        final["h"] = target.altitude_m
    return final


def _timing(scenario: Scenario, plan: PhasePlan, single_interior: bool, interval_s: float,
            t_max: float) -> tuple[int, tuple[float, float]]:
    """Mesh intervals and duration bounds of one phase."""
    game = scenario.game
    if plan.kind == PhaseKind.EXPOSURE:
        return scenario.solver.intervals_per_phase, (MIN_EXPOSURE_S, game.t_exposure_s)
    intervals = max(scenario.solver.intervals_per_phase,
                    math.ceil(plan.duration_guess_s / interval_s))
    longest = t_max
    if plan.kind == PhaseKind.STEALTH:
        # The mesh is laid out for the guessed duration; a phase stretched far beyond it
        # has intervals too long for its nodes (the re-simulation drifts).
        longest = max(intervals * MAX_STRETCH * interval_s, 2.0 * game.t_loss_s)
    return intervals, (game.t_loss_s if single_interior else 1e-3, longest)


def _path_constraints(plan: PhasePlan, models: _Models, game, p_low: float,
                      network_pd) -> list[ocp.PathConstraint]:
    path = []
    if plan.kind == PhaseKind.STEALTH:
        if p_low < 1.0:
            path.append(ocp.PathConstraint(network_pd, -np.inf, stealth_pd_bound(p_low),
                                           PD_LIMIT))
        for sec in plan.sectors:
            path.append(ocp.PathConstraint(_sector_fn(models, sec), math.cos(sec.half_rad),
                                           np.inf, f"sector_r{sec.radar}"))
    elif plan.kind == PhaseKind.EXPOSURE and game.p_high < 1.0:
        path.append(ocp.PathConstraint(network_pd, -np.inf, game.p_high, "exposure_pd"))
    return path


def _terrain_clearance(scenario: Scenario, world: World) -> list[ocp.PathConstraint]:
    if world.terrain is None:
        return []
    ground = world.ground_spline()

    def agl(x, u, t, p):
        return x[2] - ground(ca.vertcat(x[0], x[1]))
    return [ocp.PathConstraint(agl, scenario.uav.min_agl_m, np.inf, "terrain_clearance")]


def stealth_pd_bound(p_low: float) -> float:
    return p_low * (1.0 - PD_MARGIN)


def _end_window(windows, i: int, t_max: float, latest: float | None) -> tuple[float, float]:
    lo, hi = windows[i] if windows else (0.0, t_max)
    if latest is not None:
        hi = min(hi, latest)
        lo = min(lo, hi)
    return lo, hi


def _mayer(role: objective.PhaseRole, refs: References, first_weight: int):
    names = objective.integrand_names()

    def mayer(e, p):
        q = {name: e.q[k] for k, name in enumerate(names)}
        weights = {name: p[first_weight + k] for k, name in enumerate(objective.TERMS)}
        cost = objective.phase_cost(weights, e, q, role, refs)
        return 0.0 if cost is None else cost
    return mayer


def _sector_fn(models: _Models, sec: Sector):
    c, s = math.cos(sec.centre_rad), math.sin(sec.centre_rad)

    def fn(x, u, t, p):
        seen = models.at(p).detect(x)
        return seen.cos_az[sec.radar] * c + seen.sin_az[sec.radar] * s
    return fn
