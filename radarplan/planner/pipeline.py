"""From scenario to verified plan: the stages of a ``PlannerSession`` in order."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from radarplan import ocp
from radarplan.planner.session import (
    BudgetSpent,
    CandidateRecord,
    Plan,
    PlannerSession,
    PlanningError,
    Reporter,
    StageRecord,
    manual_phases,
)
from radarplan.scenario import Scenario
from radarplan.text import count
from radarplan.world import World

__all__ = ["CandidateRecord", "Options", "Plan", "PlanningError", "Reporter", "StageRecord",
           "plan"]


@dataclass
class Options:
    rules: bool = True
    weights: dict[str, float] | None = None   # objective term -> weight (default: the scenario's)
    candidate_budget: int | None = None
    reporter: Reporter = field(default_factory=Reporter)
    seed: ocp.Result | None = None   # a neighbouring plan's no-rules solve (sweeps)


def plan(scenario: Scenario, world: World, options: Options | None = None) -> Plan:
    """Run every stage; the returned plan carries its verdict (won or lost)."""
    opts = options or Options()
    session = PlannerSession(scenario, world, opts.weights or scenario.objective.resolved(),
                             opts.reporter)
    free, no_rules = session.no_rules_solve(opts.seed)
    if not opts.rules:
        session.reporter.stage("verify")
        unruled = session.refine(session.verify(free, no_rules, [], rules=False))
        unruled.no_rules = no_rules
        return unruled

    if manual_phases(scenario) is None:
        free_win = session.no_rules_plan_wins(free, no_rules)
        if free_win is not None:
            free_win.no_rules = no_rules
            return free_win
    source = session.stealth_route_solve(no_rules) or no_rules
    session.reporter.stage("schedule")
    profile, samples = session.profile(source)
    arcs = samples[3]
    tried, crossings, manual = session.candidates(profile, arcs, opts.candidate_budget)
    solver = scenario.solver
    best: Plan | None = None
    records: list[CandidateRecord] = []
    for k, cand in enumerate(tried, start=1):
        if k > 1 and time.perf_counter() - session.started > solver.planning_budget_s:
            session.reporter.note(f"planning budget {solver.planning_budget_s:g} s spent: "
                                  f"{count(len(tried) - k + 1, 'candidate')} not tried")
            break
        session.reporter.stage(f"candidate {k}/{len(tried)}: {cand.label}")
        t_cand = time.perf_counter()
        schedule, ends = session.layout(cand, profile, crossings, manual, arcs)
        try:
            result, steps = session.solve_candidate(schedule, ends, profile, samples)
        except BudgetSpent as exc:
            session.reporter.note(str(exc))
            break
        if not result.success:
            records.append(CandidateRecord(cand.label, schedule.describe(), "failed", None,
                                           "none", time.perf_counter() - t_cand))
            continue
        candidate = session.refine(session.verify(schedule, result, steps))
        records.append(CandidateRecord(cand.label, schedule.describe(),
                                       candidate.result.status.value, candidate.result.objective,
                                       candidate.verdict.label, time.perf_counter() - t_cand,
                                       candidate.verdict.reasons))
        if best is None or _better(candidate, best):
            best = candidate
        if candidate.won and solver.candidate_search == "until_won" and k < len(tried):
            session.reporter.note(f"candidate {k} won: {count(len(tried) - k, 'other candidate')} "
                                  "not tried (solver.candidate_search: all tries them)")
            break
    if best is None:
        raise PlanningError(session.diagnose())
    best.candidates = records
    best.stages = session.stages
    best.no_rules = no_rules
    return best


def _better(a: Plan, b: Plan) -> bool:
    if a.won != b.won:
        return a.won
    return a.result.objective < b.result.objective
