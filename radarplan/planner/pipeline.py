"""From scenario to verified plan: warm start, schedule, full solve, verify, refine."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from radarplan import ocp
from radarplan.models.numeric import evaluate
from radarplan.ocp.mesh import interval_errors, refine_mesh
from radarplan.planner import guess as guesses
from radarplan.planner.corridor import quiet_rcs, sampled, stealth_path
from radarplan.planner.formulation import (
    FREE,
    STEALTH,
    STEALTH_PD,
    PhasePlan,
    Schedule,
    aircraft_controls,
    build_problem,
    plan_controls,
    references,
    stealth_pd_bound,
)
from radarplan.planner.profile import profile_of
from radarplan.planner.schedule import (
    Candidate,
    build_schedule,
    find_crossings,
    manual_schedule,
    quiet_arcs,
    search_order,
)
from radarplan.scenario import Scenario
from radarplan.verify import (
    FlightPhase,
    Track,
    Verdict,
    exposure_intervals,
    judge,
    resimulate,
)
from radarplan.world import World

PROFILE_STEP_S = 0.1
DYNAMICS_TOLERANCE = 1e-4  # relative error estimate an interval must meet when refining


class PlanningError(Exception):
    """No plan could be produced (the solver failed or the scenario is infeasible)."""


class Reporter:
    """Receives progress; the CLI shows it live, tests ignore it."""

    def stage(self, name: str) -> None: ...

    def iteration(self, info: dict) -> None: ...

    def note(self, text: str) -> None: ...


@dataclass
class StageRecord:
    name: str
    wall_s: float
    ipopt_s: float = 0.0
    build_s: float = 0.0
    iterations: int = 0
    status: str = ""
    detail: str = ""


@dataclass
class CandidateRecord:
    label: str
    schedule: str
    status: str
    objective: float | None
    verdict: str
    wall_s: float
    reasons: list[str] = field(default_factory=list)


@dataclass
class Plan:
    scenario: Scenario
    world: World
    schedule: Schedule
    result: ocp.Result
    verdict: Verdict
    track: Track
    phases: list[FlightPhase]
    weights: tuple[float, float, float]
    stages: list[StageRecord] = field(default_factory=list)
    candidates: list[CandidateRecord] = field(default_factory=list)
    continuation: list[str] = field(default_factory=list)
    rules: bool = True
    warm: ocp.Result | None = None

    @property
    def won(self) -> bool:
        return self.verdict.won


@dataclass
class Options:
    rules: bool = True
    weights: tuple[float, float, float] | None = None
    candidate_budget: int | None = None
    reporter: Reporter = field(default_factory=Reporter)
    warm_guess: ocp.Result | None = None   # a neighbouring plan's warm start (sweeps)


def plan(scenario: Scenario, world: World, options: Options | None = None) -> Plan:
    """Run every stage; the returned plan carries its verdict (won or lost)."""
    t_start = time.perf_counter()
    opts = options or Options()
    weights = opts.weights or scenario.objective.weights()
    refs = references(scenario, world)
    rep = opts.reporter
    stages: list[StageRecord] = []
    solver = scenario.solver

    def solve(problem, guess, label, warm=False, bounds=None, reuse=None):
        t0 = time.perf_counter()
        r = ocp.solve(problem, guess=guess, tolerance=solver.tolerance,
                      max_iterations=solver.max_iterations, max_wall_time_s=solver.max_wall_time_s,
                      warm_start=warm, on_iteration=lambda info: rep.iteration({**info,
                                                                                "stage": label}),
                      bounds=bounds, reuse=reuse)
        stages.append(StageRecord(label, time.perf_counter() - t0, r.stats.ipopt_s,
                                  r.stats.build_s, r.stats.iterations, r.status.value))
        return r

    rep.stage("warm start")
    legs = len(scenario.route.points()) - 1
    free = Schedule([PhasePlan(FREE, leg, 600.0) for leg in range(legs)])
    warm = solve(build_problem(scenario, world, free, weights=weights, refs=refs),
                 opts.warm_guess or guesses.straight_line(scenario, free), "warm start")
    if not warm.success:
        raise PlanningError(f"warm start (no radar rules) failed: {warm.status.value} "
                            f"({warm.message})")
    if not opts.rules:
        rep.stage("verify")
        unruled = _refine(_finish(scenario, world, free, warm, weights, stages, [], [],
                                  rules=False), solve, rep, refs)
        unruled.warm = warm
        return unruled

    source = _stealth_warm_start(scenario, world, warm, weights, refs, solve, rep) or warm
    rep.stage("schedule")
    t_sched = time.perf_counter()
    leg_ends = [ph.tf for ph in source.phases]
    t = np.arange(0.0, leg_ends[-1], PROFILE_STEP_S)
    x, u = source.sol(t)
    arcs = quiet_arcs(world.rcs)
    profile = profile_of(world, t, x, leg_ends, arcs)
    game = scenario.game
    crossings = find_crossings(profile, game.p_low)
    manual = _manual_phases(scenario)
    tried = [Candidate("manual (scenario phases)", ())] if manual else search_order(
        profile, crossings, arcs, game.p_low, game.t_exposure_s, game.t_loss_s,
        opts.candidate_budget or solver.schedule_candidates)
    stages.append(StageRecord("schedule", time.perf_counter() - t_sched,
                              detail=f"{len(crossings)} peak crossings, {len(tried[0].exposures)} "
                                     f"exposures in the first of {len(tried)} candidates"))
    best: Plan | None = None
    records: list[CandidateRecord] = []
    for k, cand in enumerate(tried, start=1):
        if k > 1 and time.perf_counter() - t_start > solver.planning_budget_s:
            rep.note(f"planning budget {solver.planning_budget_s:g} s spent: "
                     f"{len(tried) - k + 1} candidate(s) not tried")
            break
        rep.stage(f"candidate {k}/{len(tried)}: {cand.label}")
        t_cand = time.perf_counter()
        if manual:
            layout = manual_schedule(manual, profile, crossings, arcs, game.p_low, game.t_exposure_s)
        else:
            layout = build_schedule(cand, profile, arcs, game.p_low)
        outcome = _solve_candidate(scenario, world, layout, profile, t, x, u, weights, refs,
                                   solve, rep)
        if outcome is None:
            records.append(CandidateRecord(cand.label, layout[0].describe(), "failed", None,
                                           "none", time.perf_counter() - t_cand))
            continue
        schedule, result, continuation = outcome
        candidate_plan = _finish(scenario, world, schedule, result, weights, stages, [],
                                 continuation)
        candidate_plan = _refine(candidate_plan, solve, rep, refs)
        records.append(CandidateRecord(cand.label, schedule.describe(),
                                       candidate_plan.result.status.value,
                                       candidate_plan.result.objective,
                                       candidate_plan.verdict.label,
                                       time.perf_counter() - t_cand,
                                       candidate_plan.verdict.reasons))
        if best is None or _better(candidate_plan, best):
            best = candidate_plan
        if candidate_plan.won and solver.candidate_search == "until_won" and k < len(tried):
            rep.note(f"candidate {k} won: {len(tried) - k} other candidate(s) not tried "
                     "(solver.candidate_search: all tries them)")
            break
    if best is None:
        raise PlanningError(_diagnose(stages))
    best.candidates = records
    best.stages = stages
    best.warm = warm
    return best


def _stealth_warm_start(scenario, world, warm, weights, refs, solve, rep):
    """A warm start that stays stealthy at the quiet aspect, when the first one does not.

    Only when the no-rules path spends longer than t_exposure in quiet-aspect coverage:
    then the shortest stealthy grid route seeds a solve with Pd <= p_low on the peak-free
    RCS, and the schedule is planned along that instead.
    """
    game = scenario.game
    quiet = world.detection_function(quiet_rcs(world))
    t = np.arange(0.0, warm.phases[-1].tf, 1.0)
    pd = np.atleast_1d(evaluate(quiet, warm.sol(t)[0])[0])
    if not any(b - a > game.t_exposure_s for a, b in exposure_intervals(t, pd, game.p_low)):
        return None
    rep.stage("stealth warm start")
    legs = stealth_path(scenario, world)
    if legs is None:
        rep.note("no stealthy grid route: scheduling on the first warm start")
        return None
    speed = 0.5 * (scenario.uav.speed_min_mps + scenario.uav.speed_max_mps)
    t_g, x_g, ends = sampled(legs, scenario.route.start.altitude_m, speed)
    u_g = plan_controls(np.vstack([np.zeros_like(t_g), np.zeros_like(t_g), np.ones_like(t_g)]))
    starts = [0.0, *ends[:-1]]
    schedule = Schedule([PhasePlan(STEALTH, k, e - b) for k, (b, e) in
                         enumerate(zip(starts, ends, strict=True))])
    result = solve(build_problem(scenario, world, schedule, weights=weights, refs=refs,
                                 detection=quiet),
                   guesses.split(schedule, t_g, x_g, u_g, ends, ends), "stealth warm start")
    return result if result.success else None


def _better(a: Plan, b: Plan) -> bool:
    if a.won != b.won:
        return a.won
    return a.result.objective < b.result.objective


def _manual_phases(scenario: Scenario) -> list[list[str]] | None:
    legs = [p.phases for p in scenario.route.points()[1:]]
    if all(kinds is None for kinds in legs):
        return None
    return [kinds or [STEALTH] for kinds in legs]


def _solve_candidate(scenario, world, layout, profile, t, x, u, weights, refs, solve, rep):
    """Continuation: first the path that respects every quiet sector with the schedule's
    timing held near the guess, then the full radar rules from there.  Relaxed p_low
    levels, when needed, re-solve the full solve's NLP with other bounds (no new build)."""
    schedule, ends = layout
    guess = guesses.split(schedule, t, x, u, profile.leg_ends, ends)
    windows = [(e - 10.0, e + 10.0) for e in ends]
    windows[-1] = (0.0, np.inf)
    steps = []
    # The quiet-sector step is a problem of its own: the same NLP with the Pd rows left
    # unbounded took 3x the iterations on Scenario 1 (185 against 66).
    shaped = solve(build_problem(scenario, world, schedule, weights=weights, refs=refs,
                                 p_low=1.0, end_windows=windows), guess, "sectors")
    if shaped.success:
        guess = shaped
        steps.append("quiet sectors with the schedule's timing held")
    problem = build_problem(scenario, world, schedule, weights=weights, refs=refs)
    full = solve(problem, guess, "full solve")
    has_pd = any(c.name == STEALTH_PD for ph in problem.phases for c in ph.path)
    if not full.success and has_pd:
        rep.note("full solve failed; relaxing p_low and tightening again")
        for level in (min(0.5, 2.5 * scenario.game.p_low), 1.5 * scenario.game.p_low):
            relaxed = solve(problem, guess, f"relaxed p_low {level:.2g}", reuse=full,
                            bounds=ocp.Bounds(path={STEALTH_PD: (-np.inf,
                                                                 stealth_pd_bound(level))}))
            if relaxed.success:
                guess = relaxed
                steps.append(f"p_low relaxed to {level:.2g}")
        full = solve(problem, guess, "full solve", reuse=full)
    if not full.success:
        return None
    steps.append(f"p_low {scenario.game.p_low:g}")
    return schedule, full, steps


def flight_phases(schedule: Schedule, result: ocp.Result) -> list[FlightPhase]:
    out = []
    for plan_phase, ph in zip(schedule.phases, result.phases, strict=True):
        breaks = tuple(ph.t0 + (ph.tf - ph.t0) * (iv["tau0"] + 1.0) / 2.0
                       for iv in ph.layout.intervals[1:])
        out.append(FlightPhase(plan_phase.kind, plan_phase.leg, ph.t0, ph.tf, breaks))
    return out


def planned_controls(result: ocp.Result):
    return lambda t: aircraft_controls(result.sol(t)[1])


def _finish(scenario, world, schedule, result, weights, stages, records, continuation,
            rules=True) -> Plan:
    t0 = time.perf_counter()
    phases = flight_phases(schedule, result)
    track = resimulate(scenario, world, result.phases[0].x[:, 0], planned_controls(result), phases,
                       restart=lambda t: result.sol(t)[0])
    verdict = judge(scenario, track, phases, planned_states=lambda t: result.sol(t)[0],
                    planned_controls=planned_controls(result),
                    waypoint_tolerance_m=scenario.solver.waypoint_tolerance_m)
    stages.append(StageRecord("verify", time.perf_counter() - t0, status=verdict.label,
                              detail="; ".join(verdict.reasons)))
    return Plan(scenario, world, schedule, result, verdict, track, phases, weights, stages,
                records, continuation, rules)


def _refine(p: Plan, solve, rep, refs) -> Plan:
    """Refine the mesh where the plan failed its check, re-solve, re-check.

    Intervals holding a stealth violation are halved; intervals whose dynamics error
    estimate exceeds the tolerance get more nodes or are split (the ocp hp rule).
    """
    rule = ocp.Refinement(tolerance=DYNAMICS_TOLERANCE, min_nodes=6,
                          max_nodes=max(p.scenario.solver.nodes_per_phase, 8))
    for round_no in range(1, p.scenario.solver.mesh_max_rounds + 1):
        if p.won:
            return p
        bad_times = [t for a, b in p.verdict.stealth_violations for t in (a, b)]
        problem = build_problem(p.scenario, p.world, p.schedule, weights=p.weights, refs=refs)
        phases, changed = [], False
        for ph, sol, lay in zip(problem.phases, p.result.phases, p.result.transcription.layouts,
                                strict=True):
            errors = interval_errors(sol, lay.node_fn, np.zeros(0))
            mesh = refine_mesh(lay.phase.mesh, errors, rule)
            mesh = _split_at(sol, mesh, bad_times)
            changed |= mesh != lay.phase.mesh
            phases.append(dataclasses.replace(ph, mesh=mesh))
        if not changed:
            return p
        rep.stage(f"refine round {round_no}")
        result = solve(dataclasses.replace(problem, phases=tuple(phases)), p.result,
                       f"refine round {round_no}", warm=True)
        if not result.success:
            return p
        p = _finish(p.scenario, p.world, p.schedule, result, p.weights, p.stages, p.candidates,
                    p.continuation + [f"mesh refined (round {round_no})"], p.rules)
    return p


def _split_at(sol: ocp.PhaseSolution, mesh: ocp.Mesh, times: list[float]) -> ocp.Mesh:
    """Halve every interval that holds one of ``times``."""
    span = sol.tf - sol.t0
    nodes, breaks = [], [0.0]
    for k, n in enumerate(mesh.nodes):
        a, b = mesh.breaks[k], mesh.breaks[k + 1]
        if any(sol.t0 + a * span <= t <= sol.t0 + b * span for t in times):
            nodes += [n, n]
            breaks += [0.5 * (a + b), b]
        else:
            nodes.append(n)
            breaks.append(b)
    return ocp.Mesh(tuple(nodes), tuple(breaks))


def _diagnose(stages: list[StageRecord]) -> str:
    failed = [s for s in stages if s.status and s.status not in ("converged", "acceptable",
                                                                 "won", "lost")]
    last = failed[-1] if failed else None
    what = f"{last.name}: {last.status}" if last else "no candidate schedule could be solved"
    return f"no feasible plan found ({what}); see docs for what makes a scenario infeasible"


