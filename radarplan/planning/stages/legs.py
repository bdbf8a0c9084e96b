"""A route of several legs planned one leg at a time, then joined into one plan.

The whole route's NLP holds every leg's phases at once: its hardest leg sets how long
every step of it takes, and one candidate schedule failing anywhere fails the route
(two generated loops: no plan in 600 s, and lost).  Each leg is planned on its own
instead, starting where the last one ended (its whole state, and the time since its
last detection as ``lead_in_s``), so a leg's trouble is that leg's and its candidates
are tried for it alone.  The legs' plans joined are then solved as one route (the time,
fuel and Pd balance of the whole, and turns at the waypoints that the legs' myopic ends
did not see) and verified; if that solve fails or loses, the joined legs are the plan.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from radarplan.inputs import objective
from radarplan.inputs.scenario import PhaseKind, Scenario, StartPoint
from radarplan.physics.models.aircraft import STATE_NAMES
from radarplan.planning import ocp
from radarplan.planning.stages.formulation import state_bounds
from radarplan.planning.stages.mending import refine
from radarplan.planning.stages.records import Plan, PlanningError, Reporter, StageRecord
from radarplan.planning.stages.session import PlannerSession
from radarplan.planning.stages.types import Schedule
from radarplan.planning.verify import exposure_intervals

JOINED = "joined solve"
HEADING = STATE_NAMES.index("heading")


def start_at(scenario: Scenario, name: str, x: np.ndarray) -> StartPoint:
    """A route start at state ``x`` (every state fixed), held within the NLP's own state
    bounds, which a flight may have grazed."""
    inner = state_bounds(scenario)
    return StartPoint(name=name, x_km=float(x[0] / 1e3), y_km=float(x[1] / 1e3),
                      altitude_m=float(np.clip(x[2], *inner["h"])),
                      speed_mps=float(np.clip(x[3], *inner["v"])),
                      heading_deg=float(math.degrees(math.remainder(x[4], 2 * math.pi))),
                      gamma_deg=float(math.degrees(np.clip(x[5], *inner["gamma"]))))


def shifted(t: float | None, by: float) -> float | None:
    """A mission-time limit as a limit of a plan starting at ``by`` (one second at least:
    a limit already passed cannot be met, and the plan says so)."""
    return None if t is None else max(t - by, 1.0)


def leg_scenario(scenario: Scenario, leg: int, start: StartPoint, elapsed_s: float,
                 budget_s: float) -> Scenario:
    """Leg ``leg`` of the route alone, from ``start`` at mission time ``elapsed_s``."""
    route = scenario.route
    point = route.points()[leg + 1]
    end = route.end.model_copy(update={
        "name": point.name, "x_km": point.x_km, "y_km": point.y_km,
        "altitude_m": point.altitude_m, "phases": None,
        "arrival_max_s": shifted(point.arrival_max_s, elapsed_s)})
    alone = route.model_copy(update={"start": start, "waypoints": [], "end": end,
                                     "max_duration_s": shifted(route.max_duration_s,
                                                               elapsed_s)})
    return scenario.model_copy(update={"route": alone, "solver": scenario.solver.model_copy(
        update={"planning_budget_s": max(budget_s, 1.0)})})


def lead_in_after(scenario: Scenario, plan: Plan) -> float | None:
    """How long the next leg must stay in stealth before an exposure, after ``plan``
    (t_loss less the time since its last detection ended); None when it ends in one."""
    track = plan.track
    detections = exposure_intervals(track.t, track.pd_network, scenario.game.p_low)
    end = float(track.t[-1])
    if detections and detections[-1][1] >= end - 1e-6:
        return None
    last = max((b for _, b in detections), default=None)
    return 0.0 if last is None else max(scenario.game.t_loss_s - (end - last), 0.0)


class _LegReporter(Reporter):
    """The whole run's reporter, each stage named with its leg."""

    def __init__(self, inner: Reporter, prefix: str):
        self.inner, self.prefix = inner, prefix

    def stage(self, name):
        self.inner.stage(f"{self.prefix}{name}")

    def iteration(self, info):
        self.inner.iteration({**info, "stage": f"{self.prefix}{info.get('stage', '')}"})

    def note(self, text):
        self.inner.note(f"{self.prefix}{text}")

    def finished(self, record):
        self.inner.finished(dataclasses.replace(record, name=f"{self.prefix}{record.name}"))

    def stopped(self):
        return self.inner.stopped()


def plan_by_legs(session: PlannerSession,
                 plan_leg: Callable[[Scenario, Reporter, float], Plan]) -> Plan:
    """Every leg planned in turn by ``plan_leg(leg scenario, reporter, lead_in_s)``, each
    given an even part of what is left of the budget, then joined (``join``) with what is
    left after them.  Raises ``PlanningError`` naming the leg that has no won plan."""
    scenario = session.scenario
    points = scenario.route.points()
    n = len(points) - 1
    start, lead, elapsed = scenario.route.start, session.lead_in_s, 0.0
    legs: list[Plan] = []
    for k in range(n):
        # Nothing is kept back for the joined solve: the legs joined are a plan already
        # (a generated loop's third leg needed all that was left; the solve had 34 s then).
        left = session.remaining_s()
        if left <= 0:
            raise PlanningError(f"planning by legs: the budget ran out before leg {k + 1}")
        sub = leg_scenario(scenario, k, start, elapsed, left / (n - k))
        name = f"leg {k + 1} of {n} ({points[k].name} -> {points[k + 1].name})"
        prefix = f"leg {k + 1}/{n}: "
        try:
            planned = plan_leg(sub, _LegReporter(session.reporter, prefix), lead)
        except PlanningError as exc:
            raise PlanningError(f"planning by legs: {name}: {exc}") from None
        session.stages.extend(dataclasses.replace(s, name=prefix + s.name)
                              for s in planned.stages)
        session.budget.charge(sum(s.work_s for s in planned.stages))
        if not planned.won:
            raise PlanningError(f"planning by legs: {name} lost: "
                                + "; ".join(planned.verdict.reasons))
        lead = lead_in_after(sub, planned)
        if lead is None and k + 1 < n:
            raise PlanningError(f"planning by legs: {name} ends inside a detection")
        legs.append(planned)
        end = planned.result.phases[-1]
        elapsed += end.tf
        start = start_at(scenario, points[k + 1].name, end.x[:, -1])
    return join(session, legs)


def join(session: PlannerSession, legs: list[Plan]) -> Plan:
    """The legs' plans as one schedule and one point of the whole route's NLP, solved from
    there and verified; the joined legs themselves, verified as one, when that solve fails
    or its plan loses (refined only when the joined legs lose too: a won plan is at hand,
    and a generated near-coverage target's refinement of a lost joined solve took 100 s)."""
    # A leg whose no-rules plan won is one free phase: held in stealth in the whole route,
    # where it kept p_low, or the joined solve takes it into coverage (a generated near-coverage target).
    schedule = Schedule([dataclasses.replace(ph, leg=k, kind=PhaseKind.STEALTH
                                             if ph.kind == PhaseKind.FREE else ph.kind)
                         for k, p in enumerate(legs) for ph in p.schedule.phases])
    names = schedule.names()
    pieces, offset, turns = [], 0.0, 0.0
    for p in legs:
        if pieces:
            # A leg starts on a heading in (-180, 180] deg: whole turns on from the last.
            gap = pieces[-1].x[HEADING, -1] - p.result.phases[0].x[HEADING, 0]
            turns = 2.0 * math.pi * round(gap / (2.0 * math.pi))
        for ph in p.result.phases:
            pieces.append(_later(ph, offset, turns))
        offset += p.result.phases[-1].tf
    guess = dict(zip(names, pieces, strict=True))
    problem = _on_meshes(session.problem(schedule), legs)
    steps = [f"planned leg by leg ({len(legs)} legs), then joined"]
    session.reporter.stage("legs joined")
    t0 = time.perf_counter()
    method = session.scenario.solver.method
    stitched = session.verify(schedule, ocp.laid_out(problem, guess, method), steps)
    # Never solved as one, it has the value its flight measures (its control effort left
    # out), so that it compares with the solved plans.
    stitched.result.objective = objective.flown_value(session.weights, stitched.track,
                                                      session.refs)
    session.record(StageRecord("legs joined", time.perf_counter() - t0,
                               status=stitched.verdict.label))
    session.reporter.stage(JOINED)
    try:
        result = session.solve(problem, guess, JOINED)
    except PlanningError:   # the budget: the joined legs stand
        result = None
    if result is not None and result.success:
        whole = session.verify(schedule, result, [*steps, "solved as one route"])
        if not stitched.won:
            whole = refine(session, whole)
        if whole.won or not stitched.won:
            return _with_records(whole, legs)
    stitched.continuation.append("the solve as one route failed or lost: the legs' plans "
                                 "joined are kept")
    return _with_records(stitched, legs)


def _on_meshes(problem: ocp.Problem, legs: list[Plan]) -> ocp.Problem:
    """``problem`` on the legs' own meshes, so that the joined legs laid out on it are
    their verified polynomials (on other nodes, a generated near-coverage target's
    climbing last leg, flown open loop, stalled)."""
    meshes = [ph.mesh for p in legs for ph in p.result.transcription.problem.phases]
    return dataclasses.replace(problem, phases=tuple(
        dataclasses.replace(ph, mesh=m) for ph, m in zip(problem.phases, meshes, strict=True)))


def _later(ph: ocp.PhaseSolution, by: float, turns: float) -> ocp.PhaseSolution:
    x = ph.x.copy()
    x[HEADING] += turns
    return dataclasses.replace(ph, t0=ph.t0 + by, tf=ph.tf + by, t=ph.t + by,
                               t_col=ph.t_col + by, x=x)


def _with_records(plan: Plan, legs: list[Plan]) -> Plan:
    plan.candidates = [dataclasses.replace(c, label=f"leg {k + 1}: {c.label}")
                       for k, p in enumerate(legs) for c in p.candidates]
    return plan
