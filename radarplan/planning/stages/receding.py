"""A short re-plan of the next minute, built once and re-solved in a fraction of a second.

Re-planning the whole rest of a mission against a radar that has just appeared takes
seconds to minutes (every stage of ``plan``, a new NLP for the new radar count).  The
receding-horizon manoeuvre is a fixed-size NLP instead, built before take-off for the
radars known then plus ``slots`` dormant threats whose site, strength and Pfa are
parameters (cvxpy's parameters, rockit's MPC): when a threat appears it fills a slot, and
the NLP is re-solved from the aircraft's state with no build.

Four phases, always: a ``lead`` (an exposure) as long as a running track may still last
(zero when none runs), ``hold1`` in stealth, ``cross`` (a short exposure, zero unless a
radar is swept across an RCS peak) and ``hold2`` in stealth; in the stealth phases each
radar that a peak could reach is kept in a quiet arc.  A few arc choices are tried in
turn (``options``).  The cost-to-go is the distance from the horizon's end to a point
along a course (a stealthy route round the threats), plus the stealth Pd and the Pd at
the end, and a small control effort.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from radarplan.inputs.scenario import PhaseKind, Scenario
from radarplan.physics.models.aircraft import G0, STATE_NAMES, dynamics
from radarplan.physics.models.radar import Radar
from radarplan.physics.world import RADAR_FIELDS, World
from radarplan.planning import ocp
from radarplan.planning.stages.budget import iteration_cost_s, wall_net
from radarplan.planning.stages.formulation import (
    PD_LIMIT,
    PLAN_CONTROLS,
    aircraft_controls,
    control_bounds,
    state_bounds,
)
from radarplan.planning.stages.profile import arc_index, quiet_arcs
from radarplan.planning.stages.schedule import RELEVANT_FRACTION, SECTOR_MARGIN_RAD
from radarplan.planning.stages.session import planned_controls
from radarplan.planning.stages.types import Sampled
from radarplan.planning.verify import FlightPhase, Track, resimulate

# A dormant slot: far beyond any range and with no strength, so it sees nothing.
DORMANT_SITE_M = 1.0e7
NO_SECTOR = -2.0          # a sector row's lower bound that always holds (cos >= -2)
HOLD_INTERVAL_S = 15.0
HOLD_NODES = 5
LEAD_NODES = 4
PD_WEIGHT = 0.1
END_PD_WEIGHT = 1.0
EFFORT_WEIGHT = 1e-2
SMOOTH_DISTANCE_M = 100.0   # keeps the distance cost smooth when the end is on the point
# A sweep leaves the threat in its new arc this long at least: the manoeuvre ends in
# stealth, with the track ended, where the rest of the route takes over.
AFTER_SWEEP_S = 20.0
# No refinement round fits in a second: the manoeuvre keeps wider margins than a plan
# (whose mesh is refined where the verifier finds a blip): Pd 10 % under p_low at the
# nodes (a plan's stealth phases keep formulation.PD_MARGIN), and a sweep's exposure
# phase at most 60 % of t_exposure, for the detections that spill over its ends between
# nodes.
MANOEUVRE_PD_MARGIN = 0.1
SWEEP_FRACTION = 0.6
MIN_PHASE_S = 1e-3   # a phase the solve left shorter is not flown
KINDS = (PhaseKind.EXPOSURE, PhaseKind.STEALTH, PhaseKind.EXPOSURE, PhaseKind.STEALTH)
# A manoeuvre is wanted within a second: a try that has not converged by then moves on.
MAX_ITERATIONS = 80
MAX_STEALTHY_ITERATIONS = 50   # the stealthy try converges in 20-40 when it can at all


@dataclass
class Manoeuvre:
    """A solved horizon manoeuvre (times from its start), its lead's length and how the
    tries went."""

    result: ocp.Result
    lead_s: float
    horizon_s: float
    wall_s: float
    work_s: float        # counted (budget.iteration_cost_s), every try's
    iterations: int
    reused: bool         # every try was solved on a solver built before

    @property
    def success(self) -> bool:
        return self.result.success

    @property
    def swept(self) -> bool:
        """Whether it sweeps a threat across an RCS peak (a short exposure)."""
        return self.result.phases[2].tf - self.result.phases[2].t0 > MIN_PHASE_S

    def flight(self, scenario: Scenario, world: World, leg: int
               ) -> tuple[Track, list[FlightPhase]]:
        """The manoeuvre re-flown by the verifier (its zero-length phases left out)."""
        r = self.result
        phases = [FlightPhase(kind, leg, ph.t0, ph.tf, ph.break_times)
                  for kind, ph in zip(KINDS, r.phases, strict=True)
                  if ph.tf - ph.t0 > MIN_PHASE_S]
        track = resimulate(scenario, world, r.phases[0].x[:, 0], planned_controls(r), phases,
                           restart=lambda t: r.sol(t)[0])
        return track, phases


class HorizonPlanner:
    """The horizon NLP of one scenario: its known radars and ``slots`` threat slots."""

    def __init__(self, scenario: Scenario, world: World, slots: int = 1,
                 horizon_s: float = 90.0, cache: ocp.SolverCache | None = None):
        self.scenario, self.slots, self.horizon_s = scenario, slots, horizon_s
        dormant = Radar(name="dormant", x_m=DORMANT_SITE_M, y_m=DORMANT_SITE_M, h_m=0.0,
                        ref_range_m=1.0, ref_rcs_m2=1.0, ref_pd=0.5)
        self.world = replace(world, radars=(*world.radars, *([dormant] * slots)),
                             _functions={})
        self.arcs = quiet_arcs(world.rcs)
        self.last_status = ""   # of the last try of the last solve (for the timeline)
        self.work_s = 0.0       # counted work of the last solve's tries
        self.cache = cache if cache is not None else ocp.SolverCache(size=2)
        self.radar_names = [f"radar{k + 1}_{f}" for k in range(len(self.world.radars))
                         for f in RADAR_FIELDS]

    @property
    def n_radars(self) -> int:
        return len(self.world.radars)

    def problem(self, x0: np.ndarray, lead_max_s: float, hold_min_s: float,
                cross_max_s: float, after_min_s: float = 0.0) -> ocp.Problem:
        """The horizon NLP from state ``x0``: its values are bounds, so any ``x0`` and
        phase limits re-use one built solver."""
        scenario, world, n = self.scenario, self.world, self.n_radars
        game = scenario.game
        xb, ub = state_bounds(scenario), control_bounds(scenario)
        x0 = np.array(x0, dtype=float)
        for name, k in (("h", 2), ("v", 3), ("gamma", 5)):
            x0[k] = float(np.clip(x0[k], *xb[name]))
        n_vals = len(RADAR_FIELDS) * n
        sec0, ref0 = n_vals, n_vals + 4 * n
        v_mid = 0.5 * (scenario.uav.speed_min_mps + scenario.uav.speed_max_mps)
        span = [ub[c][1] - ub[c][0] for c in PLAN_CONTROLS]
        trim = (0.0, 0.0, 0.0, 1.0)
        horizon = self.horizon_s
        lead_max, cross_max = max(lead_max_s, 0.0), max(cross_max_s, 0.0)
        total = horizon + lead_max

        def rates(x, u, t, p):
            return dynamics(x, aircraft_controls(u), G0)

        def seen(x, p):
            return world.detect(x, None, None, p[:n_vals])

        def pd(x, u, t, p):
            return seen(x, p).pd_network

        def effort(x, u, t, p):
            return EFFORT_WEIGHT / horizon * sum(
                ((u[k] - trim[k]) / span[k]) ** 2 for k in range(4) if span[k] > 0)

        def sector(hold, k):
            c = sec0 + 2 * n * hold + 2 * k

            def fn(x, u, t, p):
                s = seen(x, p)
                return s.cos_az[k] * p[c] + s.sin_az[k] * p[c + 1]
            return fn

        def cost_to_go(e, p):
            gap = ca.sqrt((e.xf[0] - p[ref0]) ** 2 + (e.xf[1] - p[ref0 + 1]) ** 2 +
                          SMOOTH_DISTANCE_M ** 2)
            # Ending close to coverage leaves the next step no room: the end's Pd counts.
            return gap / (v_mid * horizon) + END_PD_WEIGHT * pd(e.xf, None, None, p) / game.p_low

        def stealthy(hold):
            return [ocp.PathConstraint(pd, -np.inf, (1.0 - MANOEUVRE_PD_MARGIN) * game.p_low,
                                       PD_LIMIT),
                    *(ocp.PathConstraint(sector(hold, k), NO_SECTOR, np.inf,
                                         f"sector{hold + 1}_r{k + 1}") for k in range(n))]

        def pd_cost(e, p):
            return PD_WEIGHT * e.q[0] / (horizon * game.p_low)

        def phase(name, t0, tf, duration, nodes, intervals, path=(), mayer=None,
                  integrals=None, initial=None):
            return ocp.Phase(name, STATE_NAMES, PLAN_CONTROLS, rates, state_bounds=xb,
                             control_bounds=ub, initial=initial or {}, t0=t0, tf=tf,
                             duration=duration, lagrange=effort, path=list(path),
                             integrals=integrals, mayer=mayer,
                             mesh=ocp.Mesh.uniform(intervals, nodes))

        exposure = [] if game.p_high >= 1.0 else [
            ocp.PathConstraint(pd, -np.inf, game.p_high, "exposure_pd")]
        intervals = max(1, math.ceil(horizon / HOLD_INTERVAL_S))
        phases = [
            phase("lead", 0.0, (0.0, lead_max), (0.0, lead_max), LEAD_NODES, 1, exposure,
                  initial=dict(zip(STATE_NAMES, map(float, x0), strict=True))),
            phase("hold1", (0.0, lead_max), (0.0, total), (min(hold_min_s, horizon), horizon),
                  HOLD_NODES, intervals, stealthy(0), pd_cost, pd),
            phase("cross", (0.0, total), (0.0, total), (0.0, cross_max), LEAD_NODES, 1,
                  exposure),
            phase("hold2", (0.0, total), (total, total), (min(after_min_s, horizon), horizon),
                  HOLD_NODES,
                  intervals, stealthy(1), lambda e, p: cost_to_go(e, p) + pd_cost(e, p), pd),
        ]
        params = [ocp.Parameter(name, value=0.0) for name in self.radar_names]
        params += [ocp.Parameter(f"sector{h + 1}_{k + 1}_{c}", value=0.0)
                   for h in range(2) for k in range(n) for c in ("cos", "sin")]
        params += [ocp.Parameter("ref_x", value=0.0), ocp.Parameter("ref_y", value=0.0)]
        return ocp.Problem(phases, parameters=params)

    def values(self, radars: list[Radar], sectors: tuple[dict, dict],
               ref_xy: tuple[float, float]) -> dict[str, float]:
        """The fixed parameters for the known radars followed by ``radars`` in slots."""
        if len(radars) > self.n_radars:
            raise ValueError(f"{len(radars)} radars for {self.n_radars} slots")
        world = replace(self.world, radars=(*radars, *self.world.radars[len(radars):]),
                        _functions={})
        out = dict(zip(self.radar_names, map(float, world.radar_values()), strict=True))
        for h, arcs in enumerate(sectors):
            for k in range(self.n_radars):
                centre = arcs.get(k, (0.0, math.pi))[0]
                out[f"sector{h + 1}_{k + 1}_cos"] = math.cos(centre)
                out[f"sector{h + 1}_{k + 1}_sin"] = math.sin(centre)
        out["ref_x"], out["ref_y"] = map(float, ref_xy)
        return out

    def arcs_along(self, world: World, x0: np.ndarray, x: np.ndarray) -> dict[int, int]:
        """Per radar of ``world`` that a peak could reach along states ``x``, the quiet
        arc it is in at state ``x0`` (a column)."""
        from radarplan.physics.models.rcs import loudest_rcs_m2

        if len(self.arcs) == 1 and self.arcs[0][1] >= math.pi:
            return {}
        seen = world.detect(x0)
        aspect = np.arctan2(seen.sin_az[:, 0], seen.cos_az[:, 0])
        peak = world.pd_at_rcs(x, loudest_rcs_m2(world.rcs))
        out = {}
        for k in range(len(world.radars)):
            if peak[k].max() <= RELEVANT_FRACTION * self.scenario.game.p_low:
                continue
            idx = int(arc_index(np.array([aspect[k]]), self.arcs)[0])
            if idx >= 0:
                out[k] = idx
        return out

    def _sectors(self, arcs: dict[int, int]) -> dict[int, tuple[float, float]]:
        return {k: (self.arcs[a][0], max(self.arcs[a][1] - SECTOR_MARGIN_RAD, 0.0))
                for k, a in arcs.items()}

    def options(self, world: World, ahead: np.ndarray, start: dict[int, int],
                new: list[int]) -> list[dict[int, int]]:
        """The quiet arcs of the second hold to try, in order: no sweep (the cheapest to
        solve, and stealthy throughout); the arcs the course has the radars in at the
        state ``ahead`` on it (the sweeps it implies, old radars' too: turning away from a
        threat can swing one behind across a peak); each new threat swept across the peak
        on the side the course passes it on, then across the other."""
        seen = world.detect(np.asarray(ahead, dtype=float)[:, None])
        aspect = np.arctan2(seen.sin_az[:, 0], seen.cos_az[:, 0])
        along = dict(start)
        for k in start:
            arc = int(arc_index(np.array([aspect[k]]), self.arcs)[0])
            if arc >= 0:
                along[k] = arc
        out = [start] + ([along] if along != start else [])
        for k in new:
            if k not in start or len(self.arcs) < 2:
                continue
            side = 1 if float(seen.sin_az[k, 0]) >= 0 else -1
            for step in (side, -side):
                option = {**start, k: (start[k] + step) % len(self.arcs)}
                if option not in out:
                    out.append(option)
        return out

    def solve(self, x0: np.ndarray, radars: list[Radar], reference: Sampled, *,
              course: Sampled | None = None, new: list[int] = (), lead_max_s: float = 0.0,
              lead_in_s: float = 0.0, deadline_s: float | None = None,
              wall: bool = False, accept=None) -> Manoeuvre | None:
        """The manoeuvre from ``x0`` against ``radars`` (the known ones, then the threats;
        ``new`` the indices of those just learnt of): the first that solves and that
        ``accept(manoeuvre)`` takes, or None.  ``reference`` is the plan being flown (from
        ``x0`` on), ``course`` a route round the threats (default ``reference``): the
        stealthy try starts from whichever of the two the radars see less of, the sweeps
        from the course, and the cost-to-go is measured to a point along the course.
        ``deadline_s`` bounds the tries' counted work (``wall``: their wall time)."""
        t_start = time.perf_counter()
        world = replace(self.world, radars=tuple(radars), _functions={})
        horizon, game = self.horizon_s, self.scenario.game
        course = reference if course is None else course
        lead_max = max(lead_max_s, 0.0)
        t_guess = np.linspace(0.0, horizon, 61)
        ref = _point_ahead(course, horizon)
        guesses = [_sampled_at(path, t_guess) for path in (reference, course)]
        start = self.arcs_along(world, np.asarray(x0, dtype=float)[:, None],
                                np.hstack([g[0] for g in guesses]))
        first = self._sectors(start)
        # The stealthy try starts from whichever path the radars see less of.
        stealthiest = min(guesses, key=lambda g: float(np.sum(
            world.detect(g[0]).pd_network > (1.0 - MANOEUVRE_PD_MARGIN) * game.p_low)))
        solver = self.scenario.solver
        iterations, last, built = 0, None, False
        self.last_status, self.work_s = "", 0.0
        counted = deadline_s is not None and not wall
        net = None if deadline_s is None else deadline_s if wall else wall_net(deadline_s)

        def count(info) -> bool:
            cost = iteration_cost_s(info["kkt_nonzeros"])
            self.work_s += cost
            # As the planner's budget: an iteration that would end past it is not begun.
            return counted and self.work_s + cost > deadline_s

        for second in self.options(world, guesses[1][0][:, -1], start, list(new)):
            sweep = second != start
            xg, ug = guesses[1] if sweep else stealthiest
            used = (time.perf_counter() - t_start) if wall else self.work_s
            left = None if deadline_s is None else deadline_s - used
            if left is not None and left <= 0:
                break
            hold_min = max(lead_in_s, game.t_loss_s if lead_max > 0 else 0.0) if sweep else 0.0
            cross = game.t_exposure_s * SWEEP_FRACTION if sweep else 0.0
            sectors = (first, self._sectors(second))
            bounds = ocp.Bounds(path={
                f"sector{h + 1}_r{k + 1}": (math.cos(arcs[k][1]) if k in arcs else NO_SECTOR,
                                            np.inf)
                for h, arcs in enumerate(sectors) for k in range(self.n_radars)})
            problem = self.problem(x0, lead_max, hold_min, cross,
                                   AFTER_SWEEP_S if sweep else 0.0)
            r = ocp.solve(problem, solver.method,
                          guess=_guess(x0, lead_max, t_guess, xg, ug, hold_min),
                          tolerance=solver.tolerance,
                          max_iterations=MAX_ITERATIONS if sweep else MAX_STEALTHY_ITERATIONS,
                          max_wall_time_s=None if net is None else
                          max(net - (time.perf_counter() - t_start), 1e-3),
                          values=self.values(radars, sectors, ref), bounds=bounds,
                          cache=self.cache, on_iteration=count)
            iterations += r.stats.iterations
            built = built or r.stats.reused < len(r.stats.rounds)
            self.last_status = r.status.value
            last = Manoeuvre(r, float(r.phases[0].tf), horizon, time.perf_counter() - t_start,
                             self.work_s, iterations, not built)
            if r.success and (accept is None or accept(last)):
                return last
        return None


def _guess(x0, lead_max, t_guess, xg, ug, hold_min) -> dict[str, ocp.Guess]:
    """The reference laid over the phases: the lead and the sweep short, the holds
    sharing the rest."""
    lead = max(lead_max, 1e-3)
    split = float(np.clip(max(hold_min, 0.5 * t_guess[-1]), 1.0, t_guess[-1] - 2.0))
    a = t_guess <= split
    b = t_guess >= split + 1.0
    return {"lead": ocp.Guess(np.array([0.0, lead]), np.column_stack([x0, x0]), ug[:, :2]),
            "hold1": ocp.Guess(t_guess[a] + lead, xg[:, a], ug[:, a]),
            "cross": ocp.Guess(np.array([split, split + 1.0]) + lead,
                               np.vstack([np.interp([split, split + 1.0], t_guess, row)
                                          for row in xg]), ug[:, :2]),
            "hold2": ocp.Guess(t_guess[b] + lead, xg[:, b], ug[:, b])}


def _sampled_at(path: Sampled, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([np.interp(t, path.t, row) for row in path.x]),
            np.array([np.interp(t, path.t, row) for row in path.u]))


def _point_ahead(reference: Sampled, horizon_s: float) -> tuple[float, float]:
    """The reference's position ``horizon_s`` after the horizon's end (its end, if
    sooner): where the plan being replaced would be a little later."""
    t = min(2.0 * horizon_s, float(reference.t[-1]))
    return (float(np.interp(t, reference.t, reference.x[0])),
            float(np.interp(t, reference.t, reference.x[1])))
