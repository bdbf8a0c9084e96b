"""The starts of a planning run: the no-rules solve (the route with no radar rule) and
the stealth-route solve (a grid route that is stealthy at the quiet aspect, flown)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from radarplan.inputs.objective import PD_TERM
from radarplan.inputs.scenario import PhaseKind
from radarplan.planning import ocp
from radarplan.planning.stages import guess as guesses
from radarplan.planning.stages.corridor import sampled, stealth_path
from radarplan.planning.stages.records import BudgetSpent, Plan, PlanningError
from radarplan.planning.stages.types import PhasePlan, Sampled, Schedule
from radarplan.planning.verify import exposure_intervals

if TYPE_CHECKING:
    from radarplan.planning.stages.session import PlannerSession

# The no-rules plan's Pd is looked at densely on this clock before it is re-simulated.
PROFILE_STEP_S = 0.1
# The stealth-route solve only improves a start: it may use this much of the budget left
# (a 5-radar table case took all of its 180 s there, at up to 5 s per iteration).
STEALTH_ROUTE_SHARE = 0.25


def no_rules_solve(session: PlannerSession, seed: ocp.Result | None = None) -> tuple[Schedule, ocp.Result]:
    """The route flown with no radar rule, from straight legs (or ``seed``)."""
    session.reporter.stage("no-rules solve")
    free = Schedule.free(len(session.scenario.route.points()) - 1)
    result = session.solve(session.problem(free), seed or guesses.straight_line(session.scenario, free),
                        "no-rules solve")
    if not result.success:
        raise PlanningError(session.diagnose())
    return free, result


def no_rules_restart(session: PlannerSession, free: Schedule, direct: ocp.Result) -> ocp.Result:
    """The no-rules optimum reached from the peak-free RCS's, when better than
    ``direct`` (the one from straight legs) on the same objective.

    With the peaks, the stealth-Pd term has a bump wherever a node sees a radar on a
    peak, and the solve from straight legs settles among the local optima of where
    the nodes fall: on a generated loop at 2.60, against 2.32 from the peak-free optimum.
    """
    quiet = session.world.quiet_rcs()
    if quiet == session.world.rcs or not session.weights.get(PD_TERM, 0.0):
        return direct   # the same problem (with no Pd term the RCS is not in it)
    try:
        label = "no-rules solve, peak-free RCS"
        session.reporter.stage(label)
        start = session.solve(session.problem(free, rcs=quiet),
                           guesses.straight_line(session.scenario, free), label)
        if not start.success:
            return direct
        label = "no-rules solve from the peak-free optimum"
        session.reporter.stage(label)
        again = session.solve(session.problem(free), start, label)
    except BudgetSpent:
        return direct
    return again if again.success and again.objective < direct.objective else direct


def no_rules_plan_wins(session: PlannerSession, free: Schedule, no_rules: ocp.Result) -> Plan | None:
    """The no-rules plan, when it already wins the game: it is then the optimum with
    the rules too (they bind nowhere on it), and the radar stages are skipped.  A dense
    look at its Pd decides first whether the re-simulation is worth running."""
    t = np.arange(0.0, no_rules.phases[-1].tf, PROFILE_STEP_S)
    if session.world.detect(no_rules.sol(t)[0]).pd_network.max() >= session.scenario.game.p_low:
        return None
    plan = session.verify(free, no_rules, ["no radar rule binds: the no-rules plan wins"])
    return plan if plan.won else None


def stealth_route_solve(session: PlannerSession, path: Sampled) -> Sampled | None:
    """A start that stays stealthy at the quiet aspect, when ``path`` (the no-rules
    solve, or the plan being re-planned) does not.

    Only when the path spends longer than t_exposure in quiet-aspect coverage: then
    the shortest stealthy grid route seeds a solve with Pd <= p_low on the peak-free
    RCS, and the schedule is planned along that instead; along the grid route itself
    when that solve fails or outruns its STEALTH_ROUTE_SHARE of the budget left.
    """
    scenario, game = session.scenario, session.scenario.game
    quiet = session.world.quiet_rcs()
    every = max(1, int(round(1.0 / max(float(np.median(np.diff(path.t))), 1e-3))))
    t, x = path.t[::every], path.x[:, ::every]
    pd = session.world.detect(x, quiet).pd_network
    if not any(b - a > game.t_exposure_s for a, b in exposure_intervals(t, pd, game.p_low)):
        return None
    session.reporter.stage("stealth-route solve")
    legs = stealth_path(scenario, session.world)
    if legs is None:
        session.reporter.note("no stealthy grid route: scheduling on the no-rules solve")
        return None
    return fly_stealthy(session, legs, "stealth-route solve")


def fly_stealthy(session: PlannerSession, legs: list[np.ndarray], label: str) -> Sampled:
    """Grid polylines (one per leg) flown by a solve that keeps Pd <= p_low on the
    peak-free RCS, within STEALTH_ROUTE_SHARE of the budget left; the polylines
    themselves, flown at cruise speed, when it fails."""
    speed = 0.5 * (session.scenario.uav.speed_min_mps + session.scenario.uav.speed_max_mps)
    grid_path = sampled(legs, speed)
    t_g, x_g, u_g, ends = grid_path.t, grid_path.x, grid_path.u, grid_path.leg_ends
    starts = [0.0, *ends[:-1]]
    schedule = Schedule([PhasePlan(PhaseKind.STEALTH, k, e - b) for k, (b, e) in
                         enumerate(zip(starts, ends, strict=True))])
    with session.budget.limited(STEALTH_ROUTE_SHARE):
        result = session.solve(session.problem(schedule, rcs=session.world.quiet_rcs()),
                               guesses.split(schedule, t_g, x_g, u_g, ends, ends), label)
    if result.success:
        return session.sampled(result)
    session.reporter.note(f"{label} failed: scheduling along the grid route")
    return grid_path


__all__ = ["fly_stealthy", "no_rules_plan_wins", "no_rules_restart", "no_rules_solve",
           "stealth_route_solve"]
