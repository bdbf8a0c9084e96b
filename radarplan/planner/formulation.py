"""The radar game as a multi-phase optimal control problem on top of ``radarplan.ocp``.

Phases follow the schedule: per route leg, an alternation of ``stealth`` (network Pd at
most p_low, aspect kept in one quiet sector for each radar that a peak would reach) and
``exposure`` (Pd at most p_high, at most t_exposure long) phases; ``free`` phases carry
no radar rule (the warm start, and ``--no-radar-rules``).  The last phase of each leg
ends on the leg's waypoint.

The objective is Eq. (10)-(11) on normalised terms::

    J = w1 T / T_ref + w2 P_mean / p_low + w3 M / M_ref

with T_ref the straight route flown at the middle of the speed range, M_ref the fuel
of that flight at the start altitude, and P_mean the mean over stealth phases of each
phase's time-averaged network Pd.  Each term is about 1 for a reasonable plan whatever
the route's length, so a preset means the same on a 90 km and a 900 km scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from radarplan import ocp
from radarplan.models.aircraft import G0, STATE_NAMES, dynamics
from radarplan.models.numeric import evaluate
from radarplan.scenario import Scenario
from radarplan.world import World

STEALTH, EXPOSURE, FREE = "stealth", "exposure", "free"
STEALTH_PD = "stealth_pd"
# The lateral load factor is split into its positive and negative parts, so that the
# |turn rate| of the fuel model is the exact, smooth sum (g/v cos gamma)(n_y+ + n_y-)
# rather than a smoothed absolute value, whose kink at straight flight stalls IPOPT.
PLAN_CONTROLS = ("n_x", "n_y_pos", "n_y_neg", "n_h")


def aircraft_controls(u):
    """[n_x, n_y+, n_y-, n_h] -> [n_x, n_y, n_h] (CasADi or numpy rows)."""
    if isinstance(u, np.ndarray):
        return np.vstack([u[0], u[1] - u[2], u[3]])
    return ca.vertcat(u[0], u[1] - u[2], u[3])


def plan_controls(u3: np.ndarray) -> np.ndarray:
    """[n_x, n_y, n_h] rows -> the split form."""
    return np.vstack([u3[0], np.maximum(u3[1], 0.0), np.maximum(-u3[1], 0.0), u3[2]])
MIN_EXPOSURE_S = 0.5
BOUND_MARGIN = 0.01
# A plan that rides Pd = p_low exactly at the nodes pokes above it between them, and every
# such blip is an exposure breaking the t_loss rule: stealth phases aim 2 % lower.
PD_MARGIN = 0.02
MAX_STRETCH = 2.0  # a stealth phase may last up to this many times its mesh's interval_s


@dataclass(frozen=True)
class Sector:
    """Keep the aspect of one radar within ``half_rad`` of ``centre_rad`` (a quiet arc)."""

    radar: int
    centre_rad: float
    half_rad: float


@dataclass
class PhasePlan:
    kind: str
    leg: int
    duration_guess_s: float = 60.0
    sectors: tuple[Sector, ...] = ()
    crossings: tuple[int, ...] = ()

    @property
    def name(self) -> str:
        return f"leg{self.leg + 1}_{self.kind}"


@dataclass
class Schedule:
    """Phases of the whole route in order (each knows its leg)."""

    phases: list[PhasePlan] = field(default_factory=list)

    def names(self) -> list[str]:
        counts: dict[str, int] = {}
        out = []
        for ph in self.phases:
            counts[ph.name] = counts.get(ph.name, 0) + 1
            out.append(f"{ph.name}{counts[ph.name]}")
        return out

    def describe(self) -> str:
        legs: dict[int, list[str]] = {}
        for ph in self.phases:
            legs.setdefault(ph.leg, []).append(ph.kind[0].upper())
        return " | ".join(f"leg {k + 1}: {' '.join(v)}" for k, v in sorted(legs.items()))

    def exposures(self) -> int:
        return sum(ph.kind == EXPOSURE for ph in self.phases)

    def stealth_runs(self) -> list[tuple[int, int, bool]]:
        """(first, last, interior) index ranges of consecutive stealth phases.

        ``interior`` runs lie between two exposures: they must last at least t_loss.
        """
        runs, i, n = [], 0, len(self.phases)
        while i < n:
            if self.phases[i].kind != STEALTH:
                i += 1
                continue
            j = i
            while j + 1 < n and self.phases[j + 1].kind == STEALTH:
                j += 1
            interior = i > 0 and j < n - 1
            runs.append((i, j, interior))
            i = j + 1
        return runs


@dataclass(frozen=True)
class References:
    time_s: float
    fuel_kg: float
    p: float
    route_m: float


def references(scenario: Scenario, world: World) -> References:
    route = route_length_m(scenario)
    v_mid = 0.5 * (scenario.uav.speed_min_mps + scenario.uav.speed_max_mps)
    t_ref = route / v_mid
    state = [0, 0, scenario.route.start.altitude_m, v_mid, 0, 0]
    rate = float(evaluate(world.fuel.function(), state, [0.0, 0.0, 1.0])[0][0])
    return References(t_ref, rate * t_ref, scenario.game.p_low, route)


def route_points_m(scenario: Scenario) -> np.ndarray:
    return np.array([[p.x_km * 1e3, p.y_km * 1e3] for p in scenario.route.points()])


def route_length_m(scenario: Scenario) -> float:
    pts = route_points_m(scenario)
    return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))


def max_mission_time_s(scenario: Scenario) -> float:
    if scenario.route.max_duration_s is not None:
        return scenario.route.max_duration_s
    return 3.0 * route_length_m(scenario) / scenario.uav.speed_min_mps + 600.0


def state_bounds(scenario: Scenario) -> dict[str, tuple[float, float]]:
    """State bounds of the NLP: the aircraft's, pulled in by BOUND_MARGIN of each range,
    since collocation holds them only at the nodes and the flown path strays a little."""
    u = scenario.uav
    pts = route_points_m(scenario)
    span = max(np.ptp(pts[:, 0]), np.ptp(pts[:, 1]), 1e4)
    margin = max(1e5, span)

    def inner(lo, hi):
        d = BOUND_MARGIN * (hi - lo)
        return lo + d, hi - d

    return {
        "x": (pts[:, 0].min() - margin, pts[:, 0].max() + margin),
        "y": (pts[:, 1].min() - margin, pts[:, 1].max() + margin),
        "h": inner(u.altitude_min_m, u.altitude_max_m),
        "v": inner(u.speed_min_mps, u.speed_max_mps),
        "gamma": inner(math.radians(u.gamma_min_deg), math.radians(u.gamma_max_deg)),
    }


def control_bounds(scenario: Scenario) -> dict[str, tuple[float, float]]:
    u = scenario.uav
    return {"n_x": (u.n_x_min, u.n_x_max), "n_y_pos": (0.0, max(u.n_y_max, 0.0)),
            "n_y_neg": (0.0, max(-u.n_y_min, 0.0)), "n_h": (u.n_h_min, u.n_h_max)}


def build_problem(scenario: Scenario, world: World, schedule: Schedule, *,
                  weights: tuple[float, float, float], refs: References,
                  detection: ca.Function | None = None, p_low: float | None = None,
                  interval_s: float = 60.0, regularisation: float = 1e-2,
                  end_windows: list[tuple[float, float]] | None = None) -> ocp.Problem:
    """The OCP of one schedule.  ``detection`` and ``p_low`` override the scenario's
    (continuation solves use a relaxed level, the stealth warm start a peak-free RCS);
    ``end_windows`` bound
    each phase's end time (to hold a schedule's shape while its path is reshaped)."""
    game = scenario.game
    p_low = game.p_low if p_low is None else p_low
    detection = detection or world.detection_function()
    w1, w2, w3 = weights
    n_stealth = max(1, sum(ph.kind in (STEALTH, FREE) for ph in schedule.phases))
    pts = route_points_m(scenario)
    points = scenario.route.points()
    t_max = max_mission_time_s(scenario)
    names = schedule.names()
    last_of_leg = {ph.leg: i for i, ph in enumerate(schedule.phases)}
    xb, ub = state_bounds(scenario), control_bounds(scenario)
    runs = schedule.stealth_runs()
    single_interior = {i for i, j, interior in runs if interior and i == j}

    def rates(x, u, t, p):
        return dynamics(x, aircraft_controls(u), G0)

    def integrands(x, u, t, p):
        abs_turn = G0 * (u[1] + u[2]) / (x[3] * ca.cos(x[5]))
        fuel = world.fuel.rate_kg_per_s(x, aircraft_controls(u), G0, abs_turn_rate=abs_turn)
        return ca.vertcat(fuel, detection(x)[0])

    # A small control-effort term picks one plan among near-equal ones (singular arcs of
    # the load-factor model) and keeps the controls smooth enough to re-interpolate.
    span = [ub[n][1] - ub[n][0] for n in PLAN_CONTROLS]
    trim = (0.0, 0.0, 0.0, 1.0)

    def effort(x, u, t, p):
        return regularisation / refs.time_s * sum(
            ((u[k] - trim[k]) / span[k]) ** 2 for k in range(4) if span[k] > 0)

    phases = []
    for i, plan in enumerate(schedule.phases):
        start = points[0]
        initial = {}
        if i == 0:
            initial = {"x": pts[0, 0], "y": pts[0, 1], "h": start.altitude_m}
            if start.speed_mps is not None:
                initial["v"] = start.speed_mps
            if start.heading_deg is not None:
                initial["heading"] = math.radians(start.heading_deg)
        final = {}
        if last_of_leg[plan.leg] == i:
            target = points[plan.leg + 1]
            final = {"x": pts[plan.leg + 1, 0], "y": pts[plan.leg + 1, 1]}
            if target.altitude_m is not None:
                final["h"] = target.altitude_m
        if plan.kind == EXPOSURE:
            intervals = scenario.solver.intervals_per_phase
            duration = (MIN_EXPOSURE_S, game.t_exposure_s)
        else:
            intervals = max(scenario.solver.intervals_per_phase,
                            math.ceil(plan.duration_guess_s / interval_s))
            longest = t_max
            if plan.kind == STEALTH:
                # The mesh is laid out for the guessed duration; a phase stretched far
                # beyond it has intervals too long for its nodes (the re-simulation drifts).
                longest = max(intervals * MAX_STRETCH * interval_s, 2.0 * game.t_loss_s)
            duration = (game.t_loss_s if i in single_interior else 1e-3, longest)
        path = []
        if plan.kind == STEALTH and p_low < 1.0:
            path.append(ocp.PathConstraint(lambda x, u, t, p: detection(x)[0], -np.inf,
                                           stealth_pd_bound(p_low), STEALTH_PD))
        if plan.kind == STEALTH:
            for sec in plan.sectors:
                path.append(ocp.PathConstraint(_sector_fn(detection, sec), math.cos(sec.half_rad),
                                               np.inf, f"sector_r{sec.radar}"))
        elif plan.kind == EXPOSURE and game.p_high < 1.0:
            path.append(ocp.PathConstraint(lambda x, u, t, p: detection(x)[0], -np.inf,
                                           game.p_high, "exposure_pd"))
        is_last = i == len(schedule.phases) - 1
        counts_pd = plan.kind in (STEALTH, FREE)
        phases.append(ocp.Phase(
            names[i], STATE_NAMES, PLAN_CONTROLS, rates,
            state_bounds=xb, control_bounds=ub, initial=initial, final=final,
            t0=0.0 if i == 0 else (0.0, t_max),
            tf=_end_window(end_windows, i, t_max, points[plan.leg + 1].arrival_max_s
                           if last_of_leg[plan.leg] == i else None), duration=duration,
            integrals=integrands, path=path, lagrange=effort,
            mayer=_mayer(w1 if is_last else 0.0, w2 / (n_stealth * refs.p) if counts_pd else 0.0,
                         w3 / refs.fuel_kg, refs.time_s),
            mesh=ocp.Mesh.uniform(intervals, scenario.solver.nodes_per_phase)))
    links = []
    for i, j, interior in runs:
        if interior and i != j:
            links.append(ocp.Link(names[i], names[j], lambda a, b, p: b.tf - a.t0,
                                  game.t_loss_s, np.inf))
    return ocp.Problem(phases, links=links)


def stealth_pd_bound(p_low: float) -> float:
    return p_low * (1.0 - PD_MARGIN)


def _end_window(windows, i: int, t_max: float, latest: float | None) -> tuple[float, float]:
    lo, hi = windows[i] if windows else (0.0, t_max)
    if latest is not None:
        hi = min(hi, latest)
        lo = min(lo, hi)
    return lo, hi


def _mayer(w_time, w_pd, w_fuel, t_ref):
    def mayer(e, p):
        cost = w_fuel * e.q[0]
        if w_pd:
            cost = cost + w_pd * e.q[1] / (e.tf - e.t0)
        if w_time:
            cost = cost + w_time * e.tf / t_ref
        return cost
    return mayer


def _sector_fn(detection: ca.Function, sec: Sector):
    c, s = math.cos(sec.centre_rad), math.sin(sec.centre_rad)

    def fn(x, u, t, p):
        out = detection(x)
        return out[3][sec.radar] * c + out[4][sec.radar] * s
    return fn
