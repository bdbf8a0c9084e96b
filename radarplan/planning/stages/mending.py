"""A verified plan made better: its mesh refined where the dynamics need it, and the
peak crossings it strays into between nodes mended, each result verified again."""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from radarplan.planning import ocp
from radarplan.planning.stages.profile import quiet_arcs
from radarplan.planning.stages.records import BudgetSpent, Plan
from radarplan.planning.stages.schedule import mend_stray_crossings
from radarplan.planning.stages.types import Schedule

if TYPE_CHECKING:
    from radarplan.planning.stages.session import PlannerSession

DYNAMICS_TOLERANCE = 1e-4  # relative error estimate an interval must meet when refining
MEND_ROUNDS = 2   # a mended plan may stray elsewhere: one more mend, at most


def refine(session: PlannerSession, plan: Plan) -> Plan:
    """Mend the stray peak crossings of a lost plan; then, while it is still lost,
    refine the mesh where it failed its check, re-solve, re-check.

    Intervals holding a stealth violation are halved; intervals whose dynamics error
    estimate exceeds the tolerance get more nodes or are split (``ocp.refine_problem``).
    """
    rule = ocp.Refinement(tolerance=DYNAMICS_TOLERANCE, min_nodes=6,
                          max_nodes=max(session.scenario.solver.nodes_per_phase, 8))
    # Mended first: a stray crossing moves with each finer mesh rather than going
    # (a generated layout lost after three rounds, its track 15.3, 15.1 and 15.0 s long;
    # mended first it won in 126 s of its 180).
    plan = _mend_rounds(session, plan)
    for round_no in range(1, session.scenario.solver.mesh_max_rounds + 1):
        if plan.won:
            return plan
        bad = [t for a, b in plan.verdict.stealth_violations for t in (a, b)]
        halve = {ph.name: [t for t in bad if ph.t0 <= t <= ph.tf]
                 for ph in plan.result.phases}
        finer = ocp.refine_problem(plan.result.problem, plan.result, rule, halve)
        if finer is None:
            break
        refined = _resolve(session, plan, plan.schedule, finer, plan.result,
                                f"refine round {round_no}",
                                f"mesh refined (round {round_no})", warm=True)
        if refined is None:
            break
        plan = refined
    return plan


def _mend_rounds(session: PlannerSession, plan: Plan) -> Plan:
    for round_no in range(1, MEND_ROUNDS + 1):
        mended = None if plan.won else _mend_stray_crossings(session, plan)
        if mended is None:
            return plan
        # Started cold: warm, a generated closed fence's mended re-solve converged to a losing plan
        # in 533 iterations, where cold it won in 407.
        fixed = _resolve(session, plan, *mended, f"mend round {round_no}",
                              f"stray peak crossings mended (round {round_no})",
                              warm=False)
        if fixed is None:
            return plan
        plan = fixed
    return plan


def _resolve(session: PlannerSession, plan: Plan, schedule: Schedule, problem: ocp.Problem, guess,
             label: str, step: str, warm: bool) -> Plan | None:
    """``problem`` solved from ``guess`` and verified; None when the solve fails or
    the budget is spent (the plan at hand is kept: a generated loop's lost plan was dropped
    for "no plan" when a mend round found the budget spent)."""
    session.reporter.stage(label)
    try:
        result = session.solve(problem, guess, label, warm_start=warm)
    except BudgetSpent:
        return None
    if not result.success:
        return None
    return session.verify(schedule, result, plan.continuation + [step], plan.rules)


def _mend_stray_crossings(session: PlannerSession, plan: Plan):
    """(schedule, problem, guess) with the plan's stray peak crossings mended
    (``schedule.mend_stray_crossings``; a schedule without stealth phases has none),
    or None when it has none."""
    track, game = plan.track, session.scenario.game
    ends = [ph.tf for ph in plan.result.phases]
    mended = mend_stray_crossings(plan.schedule, ends, (track.t, track.phase_index,
                                  track.pd, track.azimuth_deg),
                                  quiet_arcs(session.world.rcs), game.p_low, game.t_loss_s,
                                  game.t_exposure_s)
    if mended is None:
        return None
    schedule, new_ends = mended
    # The plan is a polynomial on each interval of its mesh, kinked at the breaks:
    # sampled and re-interpolated it is no solution any more (a generated loop's started at
    # a primal infeasibility of 0.6, 3.6 on a new uniform mesh, against 1e-3 as it
    # is), so the new phases keep its breaks and nodes and start from it at them.
    old = [(ph.t0 + a * (ph.tf - ph.t0), ph.t0 + b * (ph.tf - ph.t0), n)
           for ph, spec in zip(plan.result.phases, plan.result.problem.phases, strict=True)
           for a, b, n in zip(spec.mesh.breaks[:-1], spec.mesh.breaks[1:], spec.mesh.nodes,
                              strict=True)]
    problem = session.problem(schedule)
    spans = list(zip([0.0, *new_ends[:-1]], new_ends, strict=True))
    phases = [dataclasses.replace(ph, mesh=ocp.mesh_within(old, lo, hi, ph.mesh))
              for ph, (lo, hi) in zip(problem.phases, spans, strict=True)]
    guess = {ph.name: plan.result.guess_for(ph, lo, hi)
             for ph, (lo, hi) in zip(phases, spans, strict=True)}
    return schedule, dataclasses.replace(problem, phases=phases), guess


__all__ = ["refine"]
