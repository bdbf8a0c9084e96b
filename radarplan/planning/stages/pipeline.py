"""From scenario to verified plan: the stages of a ``PlannerSession`` in order."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from radarplan.common.interrupt import Interrupted
from radarplan.common.text import count
from radarplan.inputs.objective import PD_TERM
from radarplan.inputs.scenario import Scenario
from radarplan.physics.world import World
from radarplan.planning import ocp
from radarplan.planning.stages import route_search, starts
from radarplan.planning.stages.corridor import sampled as corridor_sampled
from radarplan.planning.stages.formulation import weight_parameter
from radarplan.planning.stages.legs import plan_by_legs
from radarplan.planning.stages.mending import refine
from radarplan.planning.stages.processes import (
    Background,
    in_order,
    worker_session,
    workers,
)
from radarplan.planning.stages.records import (
    BudgetSpent,
    CandidateRecord,
    CorridorRecord,
    Plan,
    PlanningError,
    Reporter,
    StageRecord,
)
from radarplan.planning.stages.session import PlannerSession, manual_phases
from radarplan.planning.stages.types import Sampled

OWN_WEIGHTS = "objective's own weights"   # the stage re-solving a lead plan on them
# A corridor whose every point lies this close to the first plan is that plan's.
SAME_CORRIDOR_M = 5000.0
# No corridor's plan has come out below 0.89 of the search's estimate (the NLP smooths
# the grid path and picks its speeds; docs/performance.md): an estimate this much lowered
# that is still above a won first plan's objective is not planned.
PLANNED_OVER_ESTIMATE_MIN = 0.85

__all__ = ["CandidateRecord", "Options", "Plan", "PlanningError", "Reporter", "StageRecord",
           "plan"]


@dataclass
class Options:
    rules: bool = True
    weights: dict[str, float] | None = None   # objective term -> weight (default: the scenario's)
    candidate_budget: int | None = None
    reporter: Reporter = field(default_factory=Reporter)
    seed: ocp.Result | None = None   # a neighbouring plan's no-rules solve (sweeps)
    # Built solvers to re-use: share one across the plans of a sweep or a batch.
    cache: ocp.SolverCache | None = None
    # A plan started in flight: the stealth period it starts in lasts at least this long
    # if an exposure follows (t_loss less the time since the last detection ended).
    lead_in_s: float = 0.0
    # A path to schedule along instead of the no-rules solve's (a re-plan: the rest of
    # the plan being flown); its first state must be the route's start.
    source: Sampled | None = None


def plan(scenario: Scenario, world: World, options: Options | None = None) -> Plan:
    """Run every stage; the returned plan carries its verdict (won or lost)."""
    opts = options or Options()
    weights = opts.weights or scenario.objective.resolved()
    lead = lead_weights(weights) if opts.rules else None
    session = PlannerSession(scenario, world, lead or weights, opts.reporter, opts.cache,
                             opts.lead_in_s)
    try:
        planned = _led(session, opts, weights, lead)
    except PlanningError as exc:
        exc.work_s, exc.stopped_by = session.budget.spent_s(), _stopped_by(session)
        raise
    planned.work_s, planned.stopped_by = session.budget.spent_s(), _stopped_by(session)
    return planned


def _led(session: PlannerSession, opts: Options, weights: dict[str, float],
         lead: dict[str, float] | None) -> Plan:
    if lead is None:
        return _plan(session, opts)
    # The re-solve on the objective's own weights gets a corridor's share, kept back from
    # the lead plan (with corridors: 3 on Scenario 2 it found the budget spent).
    solver = session.scenario.solver
    session.budget.reserve(solver.planning_budget_s / (solver.corridors + 1))
    planned = _plan(session, opts)
    session.budget.reserve(0.0)
    return _on_own_weights(session, planned, weights)


def _stopped_by(session: PlannerSession) -> str:
    """What ended the run's last stage cut short: the wall-clock net, or "" (counted work
    or nothing: the same on any machine)."""
    return "wall_clock" if session.budget.wall_fired or any(
        s.status == "wall_clock" for s in session.stages) else ""


def lead_weights(weights: dict[str, float]) -> dict[str, float] | None:
    """The weights to plan on first, when not the objective's own.  With a stealth-Pd
    weight lighter than another term's (min_time, min_fuel) the optimum rides the p_low
    contour, and no stage starts near it: the sectors step leaves Pd free and cuts through
    coverage (Scenario 2, min_time: primal infeasibility 2.9 at the full solve's start;
    no plan in 900 s, nor in 2400 s).  So the plan is found on every term at the heaviest
    weight, the integrated objective's balance (raising the Pd weight alone, with no fuel
    weight, stalled the sectors step there), and re-solved on the objective's own weights
    (``_on_own_weights``)."""
    heaviest = max((w for name, w in weights.items() if name != PD_TERM), default=0.0)
    if weights.get(PD_TERM, 0.0) >= heaviest:
        return None
    return dict.fromkeys(weights, heaviest)


def _on_own_weights(session: PlannerSession, led: Plan, weights: dict[str, float]) -> Plan:
    """``led``, planned on the lead weights, re-solved from there on the objective's own
    (the weights are NLP parameters: no new build where the NLP is at hand) and checked
    again.  If that fails or loses where ``led`` won, ``led`` is kept, and says so."""
    lead = session.weights
    session.weigh(weights)
    session.reporter.stage(OWN_WEIGHTS)
    values = {weight_parameter(name): float(w) for name, w in weights.items()}
    why = ""
    try:
        result = session.solve(led.result.problem, led.result, OWN_WEIGHTS, values=values)
    except BudgetSpent as exc:
        result, why = None, str(exc)
    if result is not None and result.success:
        own = refine(session, session.verify(
            led.schedule, result, [*led.continuation, f"re-solved on the objective's own "
                                   f"weights from a plan on {_describe(lead)}"]))
        if own.won or not led.won:
            own.candidates, own.corridors, own.no_rules = led.candidates, led.corridors, \
                led.no_rules
            own.stages = session.stages
            return own
        why = f"its plan {own.verdict.label}"
    elif result is not None:
        why = result.status.value
    session.weigh(lead)
    led.continuation.append(f"planned on {_describe(lead)}; the re-solve on the "
                            f"objective's own weights failed ({why}): this plan is kept")
    led.stages = session.stages
    return led


def _describe(weights: dict[str, float]) -> str:
    return "weights " + ", ".join(f"{name} {w:g}" for name, w in weights.items())


def _plan(session: PlannerSession, opts: Options) -> Plan:
    """Every stage on the session's weights."""
    scenario = session.scenario
    if opts.source is not None and opts.rules and manual_phases(scenario) is None:
        return _along(session, opts.candidate_budget, opts.source, None)
    legs = _legs_started(session, opts)
    try:
        return _stages(session, opts, legs)
    finally:
        if legs is not None:
            legs.close()


def _stages(session: PlannerSession, opts: Options, legs: Background | None) -> Plan:
    scenario = session.scenario
    free, no_rules = starts.no_rules_solve(session, opts.seed)
    if not opts.rules:
        if opts.seed is None:
            no_rules = starts.no_rules_restart(session, free, no_rules)
        session.reporter.stage("verify")
        unruled = refine(session, session.verify(free, no_rules, [], rules=False))
        unruled.no_rules = no_rules
        return unruled

    if manual_phases(scenario) is not None:
        return _along(session, opts.candidate_budget, session.sampled(no_rules), no_rules)
    free_win = starts.no_rules_plan_wins(session, free, no_rules)
    if free_win is not None:
        free_win.no_rules = no_rules
        return free_win
    # With other corridors to plan, the first gets its share of the budget, not all of it.
    session.share(1.0 / scenario.solver.corridors)
    try:
        first = _first_plan(session, opts, no_rules, legs)
        failure = None
    except BudgetSpent as exc:
        if not session.budget.has_share:
            raise
        first, failure = None, exc
    except PlanningError as exc:
        first, failure = None, exc
    session.share(1.0)
    return _other_corridors(session, opts, no_rules, first, failure)


def _legs_started(session: PlannerSession, opts: Options) -> Background | None:
    """A route of several legs planned leg by leg (``planner/legs.py``) in a worker
    process, started at once, while this process plans it as one route; None where that
    does not apply (one leg, manual phases, no rules, ``solver.decompose: whole``)."""
    scenario = session.scenario
    if not opts.rules or manual_phases(scenario) is not None or opts.source is not None \
            or scenario.solver.decompose != "legs" or len(scenario.route.points()) < 3:
        return None
    session.reporter.note("the route is also planned leg by leg, in a worker process")
    # Beside the first plan, within the first plan's share (the other corridors' after).
    return Background(session, _legs_in_worker, (scenario, session.weights,
                                                 opts.candidate_budget, session.lead_in_s),
                      fraction=1.0 / scenario.solver.corridors)


def _legs_in_worker(handout, scenario: Scenario, weights, candidate_budget: int | None,
                    lead_in_s: float):
    """The route planned leg by leg in a worker: (portable plan or None, why not, its
    stages).  Each leg's candidates and corridors are solved one after another there."""
    serial = scenario.model_copy(update={"solver": scenario.solver.model_copy(
        update={"candidate_jobs": 1, "corridor_jobs": 1})})
    session = worker_session(serial, weights, handout, lead_in_s)

    def plan_leg(sub: Scenario, reporter: Reporter, lead: float) -> Plan:
        return _plan(PlannerSession(sub, session.world, weights, reporter, session.cache, lead),
                     Options(candidate_budget=candidate_budget, reporter=reporter,
                             cache=session.cache, lead_in_s=lead))
    try:
        planned = plan_by_legs(session, plan_leg)
    except PlanningError as exc:
        return None, str(exc), session.stages
    return session.portable(planned), "", session.stages


def _first_plan(session: PlannerSession, opts: Options, no_rules: ocp.Result,
                legs: Background | None) -> Plan:
    """Along the no-rules solve's corridor, as one route; and, on a route of several legs,
    the plan made leg by leg meanwhile (``_legs_started``): the better of the two, or the
    one route's when it has won before the legs are done."""
    try:
        whole, failure = _along(session, opts.candidate_budget, session.sampled(no_rules),
                                no_rules), None
    except PlanningError as exc:
        if legs is None:
            raise
        whole, failure = None, exc
    if legs is None:
        return whole
    if whole is not None and whole.won:
        # Waited for, it took a generated near-coverage target from 14 s to 134 s for the
        # same plan; and whether it is done by now depends on the machine.
        legs.close()
        session.reporter.note("the plan as one route won: planning by legs stopped")
        return whole
    try:
        saved, why, stages = legs.result(session, "the route leg by leg")
    except Interrupted:
        raise
    except Exception as exc:  # noqa: BLE001 - the side plan's failure must not lose the whole
        saved, why, stages = None, f"{type(exc).__name__}: {exc}", []
    _take_stages(session, stages, beside=legs)
    by_legs = None if saved is None else session.restore(saved)
    if by_legs is None:
        session.reporter.note(f"planned leg by leg: no plan ({why})")
    elif whole is None or _better(by_legs, whole):
        session.reporter.note("the plan made leg by leg is kept" + (
            "" if whole is None else f": {by_legs.verdict.label}, objective "
            f"{by_legs.result.objective:.5f}, against {whole.verdict.label}, "
            f"{whole.result.objective:.5f} as one route"))
        by_legs.no_rules = no_rules
        by_legs.stages = session.stages
        return by_legs
    if whole is None:
        raise failure
    return whole


def _other_corridors(session: PlannerSession, opts: Options, no_rules: ocp.Result,
                     first: Plan | None, failure: PlanningError | None) -> Plan:
    """With ``solver.corridors`` above 1: the corridor search's other routes (past other
    sides of a radar, through a gap, across coverage in short exposures), each planned
    like the first (at once in ``solver.corridor_jobs`` worker processes); the best
    verified plan is kept, and every corridor recorded."""
    scenario = session.scenario
    records = [CorridorRecord("the no-rules solve's (or the stealthy grid route)", None, None,
                              None, None if first is None else first.result.objective,
                              "none" if first is None else first.verdict.label,
                              "" if failure is None else str(failure),
                              None if first is None else _flown_km(first))]
    best = first
    if scenario.solver.corridors > 1 and session.remaining_s() > 0:
        session.reporter.stage("corridor search")
        t0 = time.perf_counter()
        found = route_search.find(scenario, session.world, scenario.solver.corridors,
                                  session.weights)
        session.record(StageRecord("corridor search", time.perf_counter() - t0,
                                   detail=f"{count(len(found), 'corridor')} found"))
        todo = []
        for k, c in enumerate(found, start=1):
            why_not = _not_planned(c, first)
            records.append(CorridorRecord(f"corridor {k}", c.length_m / 1e3, c.exposures,
                                          c.cost, None, "none", why_not))
            if not why_not:
                todo.append((k, c))
        jobs = min(workers(scenario.solver.corridor_jobs), len(todo))
        planned = _corridors_in_workers(session, opts, todo, jobs) if jobs > 1 else \
            _corridors_in_turn(session, opts, todo)
        for (k, _), (plan_k, why) in zip(todo, planned, strict=True):
            record = records[k]
            if plan_k is None:
                record.note = why
                continue
            plan_k.no_rules = no_rules
            record.objective, record.verdict = plan_k.result.objective, plan_k.verdict.label
            record.flown_km = _flown_km(plan_k)
            if best is None or _better(plan_k, best):
                best = plan_k
    if best is None:
        # A share running out says nothing of the scenario: the diagnosis says more.
        raise failure if failure is not None and not isinstance(failure, BudgetSpent) \
            else PlanningError(session.diagnose())
    best.corridors = records
    best.stages = session.stages
    return best


def _corridors_in_turn(session: PlannerSession, opts: Options, todo) -> list:
    """(plan or None, why not) of each corridor, one after another, each given an even
    part of what was left when they began (what it would get in a worker process)."""
    out = []
    allowance = session.remaining_s() / max(len(todo), 1)
    for k, c in todo:
        if session.remaining_s() <= 0:
            out.append((None, f"{session.budget_name()} spent"))
            continue
        session.budget.allow(allowance)
        try:
            out.append((_plan_corridor(session, k, c.legs, c.exposures,
                                       opts.candidate_budget), ""))
        except PlanningError as exc:
            out.append((None, str(exc)))
        finally:
            session.share(1.0)
    return out


def _corridors_in_workers(session: PlannerSession, opts: Options, todo, jobs: int) -> list:
    """As ``_corridors_in_turn``, ``jobs`` corridors at a time in worker processes, each
    given an even part of what is left when it starts (``processes.in_order``)."""
    session.reporter.stage(f"corridors {', '.join(str(k) for k, _ in todo)} in {jobs} "
                           "worker processes")
    calls = [(session.scenario, session.weights, k, c.legs, c.exposures,
              opts.candidate_budget, session.lead_in_s) for k, c in todo]
    out = []
    for saved, why, stages in in_order(session, _corridor_in_worker, jobs, calls, "corridor",
                                       shared_out=True, names=[f"corridor {k}" for k, _ in todo]):
        _take_stages(session, stages, shown=True)
        out.append((None if saved is None else session.restore(saved), why))
    return out


def _plan_corridor(session: PlannerSession, k: int, legs, exposures: int,
                   candidate_budget: int | None) -> Plan:
    """Corridor ``k``'s plan.  One that never enters quiet-aspect coverage is flown smooth
    first, as the stealthy grid route is; one with tracks as its polyline."""
    speed = 0.5 * (session.scenario.uav.speed_min_mps + session.scenario.uav.speed_max_mps)
    path = corridor_sampled(legs, speed)
    if exposures == 0:
        session.reporter.stage(f"corridor {k} stealth solve")
        path = starts.fly_stealthy(session, legs, f"corridor {k} stealth solve")
    return _along(session, candidate_budget, path, None, reroute=False)


def _not_planned(c, first: Plan | None) -> str:
    """Why corridor ``c`` is not planned beside the first plan ("" when it is)."""
    if first is None:
        return ""
    if _same_corridor(c, first):
        return "the first plan's corridor: not planned again"
    if first.won and PLANNED_OVER_ESTIMATE_MIN * c.cost > first.result.objective:
        return (f"estimated {c.cost:.4f}: even at {PLANNED_OVER_ESTIMATE_MIN:g} of that, "
                f"above the first plan's {first.result.objective:.4f}; not planned")
    return ""


def _flown_km(plan: Plan) -> float:
    return float(plan.track.distance_m[-1] / 1e3)


def _same_corridor(c, plan: Plan) -> bool:
    """Whether every node of corridor ``c`` lies within SAME_CORRIDOR_M of the plan."""
    xy = np.array([c.legs[0][:2, 0], *(p for leg in c.legs for p in leg[:2].T)])
    track = plan.track.x[:2, ::10]
    gaps = np.min(np.hypot(xy[:, 0, None] - track[0][None], xy[:, 1, None] - track[1][None]),
                  axis=1)
    return bool(gaps.max() <= SAME_CORRIDOR_M)


def _along(session: PlannerSession, candidate_budget: int | None, path: Sampled,
           no_rules: ocp.Result | None, reroute: bool = True) -> Plan:
    """The radar stages, scheduled along ``path`` (or, with ``reroute``, the stealthy
    grid route, when the path sits in quiet-aspect coverage too long)."""
    scenario = session.scenario
    routed = starts.stealth_route_solve(session, path) if reroute else None
    source = path if routed is None else routed
    session.reporter.stage("schedule")
    profile, samples = session.profile(source)
    arcs = samples[3]
    tried, crossings, manual = session.candidates(profile, arcs, candidate_budget)
    solver = scenario.solver
    best: Plan | None = None
    records: list[CandidateRecord] = []
    jobs = min(workers(solver.candidate_jobs, session.side_workers), len(tried))
    outcomes = parallel_candidates(session, tried, (profile, samples, crossings, manual),
                                   jobs) if jobs > 1 else serial_candidates(
        session, tried, (profile, samples, crossings, manual))
    for k, outcome in enumerate(outcomes, start=1):
        if outcome is None:
            break
        record, candidate = outcome
        records.append(record)
        if candidate is None:
            # What a worker found hard comes back in its record.
            session.hardest = next(iter(record.reasons), session.hardest)
            continue
        if best is None or _better(candidate, best):
            best = candidate
        if candidate.won and solver.candidate_search == "until_won" and k < len(tried):
            session.reporter.note(f"candidate {k} won: {count(len(tried) - k, 'other candidate')} "
                                  "not tried (solver.candidate_search: all tries them)")
            break
    outcomes.close()   # stops the workers of a parallel search
    if best is None:
        raise PlanningError(session.diagnose())
    best.candidates = records
    best.stages = session.stages
    best.no_rules = no_rules
    return best


def serial_candidates(session: PlannerSession, tried, shared):
    """Each candidate's (record, verified plan or None) in order; None once the budget
    is spent."""
    for k, cand in enumerate(tried, start=1):
        if k > 1 and session.remaining_s() <= 0:
            session.reporter.note(f"{session.budget_name()} spent: "
                                  f"{count(len(tried) - k + 1, 'candidate')} not tried")
            yield None
            return
        session.reporter.stage(f"candidate {k}/{len(tried)}: {cand.label}")
        try:
            yield session.try_candidate(cand, *shared)
        except BudgetSpent as exc:
            session.reporter.note(str(exc))
            yield None
            return


def parallel_candidates(session: PlannerSession, tried, shared, jobs: int):
    """As ``serial_candidates``, the candidates solved at once in ``jobs`` worker
    processes and handed back in order, so the plan kept is the serial search's; the
    workers are stopped when the caller closes the generator (a candidate won and the
    rest are not needed)."""
    session.reporter.stage(f"candidates 1-{len(tried)} in {jobs} worker processes")
    calls = [(session.scenario, session.weights, cand, shared, session.lead_in_s)
             for cand in tried]
    for outcome in in_order(session, _candidate_in_worker, jobs, calls, "candidate"):
        if outcome is None:
            yield None
            return
        record, saved, stages = outcome
        _take_stages(session, stages, shown=True)
        yield record, None if saved is None else session.restore(saved)


def _candidate_in_worker(handout, scenario: Scenario, weights, cand, shared,
                         lead_in_s: float = 0.0):
    """One candidate in a worker process: (record, portable plan or None, its stages)."""
    session = worker_session(scenario, weights, handout, lead_in_s)
    try:
        record, candidate = session.try_candidate(cand, *shared)
    except BudgetSpent:
        return None
    return record, None if candidate is None else session.portable(candidate), session.stages


def _corridor_in_worker(handout, scenario: Scenario, weights, k: int, legs, exposures: int,
                        candidate_budget: int | None, lead_in_s: float = 0.0):
    """Corridor ``k`` planned in a worker process: (portable plan or None, what failed,
    its stages).  Its candidates are solved one after another there."""
    serial = scenario.model_copy(update={"solver": scenario.solver.model_copy(
        update={"candidate_jobs": 1})})
    session = worker_session(serial, weights, handout, lead_in_s)
    try:
        planned = _plan_corridor(session, k, legs, exposures, candidate_budget)
    except PlanningError as exc:
        return None, str(exc), session.stages
    return session.portable(planned), "", session.stages


def _take_stages(session: PlannerSession, stages: list[StageRecord], shown: bool = False,
                 beside: Background | None = None) -> None:
    """A worker's stages, recorded here and their work charged (as work done beside this
    process's own since it started, for a ``Background``); shown too unless the worker's
    did it live."""
    session.stages.extend(stages)
    work = sum(s.work_s for s in stages)
    if beside is None:
        session.budget.charge(work)
    else:
        session.budget.beside(beside.started_at_s, work)
    if not shown:
        for stage in stages:
            session.reporter.finished(stage)


def _better(a: Plan, b: Plan) -> bool:
    if a.won != b.won:
        return a.won
    return a.result.objective < b.result.objective
