"""One planning run: the scenario, its world and objective, and the stages as methods.

Names of the starts: the *no-rules solve* flies the route with no radar rule; the
*stealth-route solve* flies the shortest stealthy grid route with Pd <= p_low at the
quiet aspect, when the no-rules path sits in coverage too long; IPOPT's own warm start
(``warm_start_init_point``) re-solves on a refined mesh and takes the full solve on from
the sectors plan.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from radarplan.common.interrupt import Interrupted
from radarplan.inputs.scenario import PhaseKind, Scenario
from radarplan.physics.world import World
from radarplan.planning import ocp
from radarplan.planning.stages import guess as guesses
from radarplan.planning.stages.budget import Budget, StallWatch
from radarplan.planning.stages.continuation import continue_to_full_rules
from radarplan.planning.stages.corridor import sampled, stealth_path
from radarplan.planning.stages.formulation import (
    aircraft_controls,
    build_problem,
    references,
    stealth_pd_bound,
)
from radarplan.planning.stages.profile import Profile, beyond_arc, profile_of, quiet_arcs
from radarplan.planning.stages.records import (
    BudgetSpent,
    CandidateRecord,
    Plan,
    PlanningError,
    Reporter,
    StageRecord,
)
from radarplan.planning.stages.schedule import (
    Candidate,
    build_schedule,
    find_crossings,
    manual_schedule,
    mend_stray_crossings,
    search_order,
)
from radarplan.planning.stages.types import PhasePlan, Sampled, Schedule
from radarplan.planning.verify import FlightPhase, exposure_intervals, judge, resimulate

PROFILE_STEP_S = 0.1
# The stealth-route solve only improves a start: it may use this much of the budget left
# (a 5-radar table case took all of its 180 s there, at up to 5 s per iteration).
STEALTH_ROUTE_SHARE = 0.25
DYNAMICS_TOLERANCE = 1e-4  # relative error estimate an interval must meet when refining
MEND_ROUNDS = 2   # a mended plan may stray elsewhere: one more mend, at most


class PlannerSession:
    """Holds what every stage shares; each stage is a method, recorded as it runs."""

    def __init__(self, scenario: Scenario, world: World, weights: dict[str, float],
                 reporter: Reporter | None = None, cache: ocp.SolverCache | None = None,
                 lead_in_s: float = 0.0):
        self.scenario, self.world, self.weights = scenario, world, weights
        self.lead_in_s = lead_in_s
        self.refs = references(scenario, world)
        self.reporter = reporter or Reporter()
        self.cache = cache if cache is not None else ocp.SolverCache()
        self.stages: list[StageRecord] = []
        self.budget = Budget(scenario.solver.planning_budget_s)
        self.hardest = ""   # the radar whose rules the last failed candidate broke most
        self.side_workers = 0   # worker processes at work beside this one (a Background)

    def record(self, stage: StageRecord) -> None:
        self.stages.append(stage)
        self.reporter.finished(stage)

    # -- solving one problem -------------------------------------------------------

    def problem(self, schedule: Schedule, **overrides) -> ocp.Problem:
        overrides.setdefault("lead_in_s", self.lead_in_s)
        return build_problem(self.scenario, self.world, schedule, weights=self.weights,
                             refs=self.refs, **overrides)

    def remaining_s(self) -> float:
        """What is left of the planning budget (and of the current corridor's share)."""
        return self.budget.remaining_s()

    def budget_name(self) -> str:
        return self.budget.name()

    def share(self, fraction: float) -> None:
        self.budget.share(fraction)

    def weigh(self, weights: dict[str, float]) -> None:
        """Plan from now on with these objective weights."""
        self.weights = weights

    def solve(self, problem: ocp.Problem, guess, label: str, rough: bool = False,
              **kwargs) -> ocp.Result:
        """One solve, given what is left of the budget (never more than
        ``solver.max_wall_time_s``), stopped early when it stalls (or, ``rough``, as soon
        as it has roughly settled)."""
        solver = self.scenario.solver
        t0 = time.perf_counter()
        if self.remaining_s() <= 0:
            raise BudgetSpent(f"{self.budget_name()} spent before {label}")
        stall = StallWatch(rough=rough)
        over = []

        def on_iteration(info):
            self.reporter.iteration({**info, "stage": label})
            stalled = stall.stalled(info)
            # IPOPT's own wall limit is fixed when its NLP is built, so it neither counts
            # the build nor shrinks for a re-used NLP: the budget is checked here too, and
            # an iteration that would likely end past it is not begun (one took 14 s).
            if self.remaining_s() <= stall.next_step_s():
                over.append(True)
                return True
            if stall.settled:
                return ocp.ACCEPT   # verified like any plan, as every plan is
            return self.reporter.stopped() or stalled

        r = ocp.solve(problem, solver.method, guess=guess, tolerance=solver.tolerance,
                      max_iterations=solver.max_iterations,
                      max_wall_time_s=min(solver.max_wall_time_s, self.remaining_s()),
                      on_iteration=on_iteration, cache=self.cache, **kwargs)
        status = "stalled" if stall.fired else "time_limit" if over else r.status.value
        self.record(StageRecord(label, time.perf_counter() - t0, r.stats.ipopt_s,
                                r.stats.build_s, r.stats.iterations, status,
                                detail=stall.why or r.worst_constraint,
                                reused=r.stats.reused == len(r.stats.rounds)))
        if self.reporter.stopped():
            raise Interrupted(f"stopped during {label}")
        return r

    # -- the stages ----------------------------------------------------------------

    def no_rules_solve(self, seed: ocp.Result | None = None) -> tuple[Schedule, ocp.Result]:
        """The route flown with no radar rule, from straight legs (or ``seed``)."""
        self.reporter.stage("no-rules solve")
        free = Schedule.free(len(self.scenario.route.points()) - 1)
        result = self.solve(self.problem(free), seed or guesses.straight_line(self.scenario, free),
                            "no-rules solve")
        if not result.success:
            raise PlanningError(self.diagnose())
        return free, result

    def no_rules_restart(self, free: Schedule, direct: ocp.Result) -> ocp.Result:
        """The no-rules optimum reached from the peak-free RCS's, when better than
        ``direct`` (the one from straight legs) on the same objective.

        With the peaks, the stealth-Pd term has a bump wherever a node sees a radar on a
        peak, and the solve from straight legs settles among the local optima of where
        the nodes fall: on corpus-01 at 2.60, against 2.32 from the peak-free optimum.
        """
        quiet = self.world.quiet_rcs()
        if quiet == self.world.rcs or not self.weights.get("stealth_pd", 0.0):
            return direct   # the same problem (with no Pd term the RCS is not in it)
        try:
            label = "no-rules solve, peak-free RCS"
            self.reporter.stage(label)
            start = self.solve(self.problem(free, rcs=quiet),
                               guesses.straight_line(self.scenario, free), label)
            if not start.success:
                return direct
            label = "no-rules solve from the peak-free optimum"
            self.reporter.stage(label)
            again = self.solve(self.problem(free), start, label)
        except BudgetSpent:
            return direct
        return again if again.success and again.objective < direct.objective else direct

    def no_rules_plan_wins(self, free: Schedule, no_rules: ocp.Result) -> Plan | None:
        """The no-rules plan, when it already wins the game: it is then the optimum with
        the rules too (they bind nowhere on it), and the radar stages are skipped.  A dense
        look at its Pd decides first whether the re-simulation is worth running."""
        t = np.arange(0.0, no_rules.phases[-1].tf, PROFILE_STEP_S)
        if self.world.detect(no_rules.sol(t)[0]).pd_network.max() >= self.scenario.game.p_low:
            return None
        plan = self.verify(free, no_rules, ["no radar rule binds: the no-rules plan wins"])
        return plan if plan.won else None

    def stealth_route_solve(self, path: Sampled) -> Sampled | None:
        """A start that stays stealthy at the quiet aspect, when ``path`` (the no-rules
        solve, or the plan being re-planned) does not.

        Only when the path spends longer than t_exposure in quiet-aspect coverage: then
        the shortest stealthy grid route seeds a solve with Pd <= p_low on the peak-free
        RCS, and the schedule is planned along that instead; along the grid route itself
        when that solve fails or outruns its STEALTH_ROUTE_SHARE of the budget left.
        """
        scenario, game = self.scenario, self.scenario.game
        quiet = self.world.quiet_rcs()
        every = max(1, int(round(1.0 / max(float(np.median(np.diff(path.t))), 1e-3))))
        t, x = path.t[::every], path.x[:, ::every]
        pd = self.world.detect(x, quiet).pd_network
        if not any(b - a > game.t_exposure_s for a, b in exposure_intervals(t, pd, game.p_low)):
            return None
        self.reporter.stage("stealth-route solve")
        legs = stealth_path(scenario, self.world)
        if legs is None:
            self.reporter.note("no stealthy grid route: scheduling on the no-rules solve")
            return None
        return self.fly_stealthy(legs, "stealth-route solve")

    def fly_stealthy(self, legs: list[np.ndarray], label: str) -> Sampled:
        """Grid polylines (one per leg) flown by a solve that keeps Pd <= p_low on the
        peak-free RCS, within STEALTH_ROUTE_SHARE of the budget left; the polylines
        themselves, flown at cruise speed, when it fails."""
        speed = 0.5 * (self.scenario.uav.speed_min_mps + self.scenario.uav.speed_max_mps)
        grid_path = sampled(legs, speed)
        t_g, x_g, u_g, ends = grid_path.t, grid_path.x, grid_path.u, grid_path.leg_ends
        starts = [0.0, *ends[:-1]]
        schedule = Schedule([PhasePlan(PhaseKind.STEALTH, k, e - b) for k, (b, e) in
                             enumerate(zip(starts, ends, strict=True))])
        outer = self.share_ends
        self.share_ends = time.perf_counter() + STEALTH_ROUTE_SHARE * max(self.remaining_s(),
                                                                          0.0)
        try:
            result = self.solve(self.problem(schedule, rcs=self.world.quiet_rcs()),
                                guesses.split(schedule, t_g, x_g, u_g, ends, ends), label)
        finally:
            self.share_ends = outer
        if result.success:
            return self.sampled(result)
        self.reporter.note(f"{label} failed: scheduling along the grid route")
        return grid_path

    @staticmethod
    def sampled(result: ocp.Result) -> Sampled:
        """A solve's path sampled densely, one leg per phase."""
        leg_ends = [ph.tf for ph in result.phases]
        t = np.arange(0.0, leg_ends[-1], PROFILE_STEP_S)
        x, u = result.sol(t)
        return Sampled(t, x, u, leg_ends)

    def profile(self, source: Sampled) -> tuple[Profile, tuple]:
        """The source path as the scheduler sees it; and the samples."""
        arcs = quiet_arcs(self.world.rcs)
        return profile_of(self.world, source.t, source.x, source.leg_ends, arcs), \
            (source.t, source.x, source.u, arcs)

    def candidates(self, profile: Profile, arcs, budget: int | None = None
                   ) -> tuple[list[Candidate], list, list | None]:
        """The schedules to try in order, the crossings they refer to, manual phases."""
        t0 = time.perf_counter()
        game, solver = self.scenario.game, self.scenario.solver
        crossings = find_crossings(profile, game.p_low)
        manual = manual_phases(self.scenario)
        tried = [Candidate("manual (scenario phases)", ())] if manual else search_order(
            profile, crossings, arcs, game.p_low, game.t_exposure_s, game.t_loss_s,
            budget or solver.schedule_candidates)
        self.record(StageRecord(
            "schedule", time.perf_counter() - t0,
            detail=f"{len(crossings)} peak crossings, {len(tried[0].exposures)} exposures in "
                   f"the first of {len(tried)} candidates"))
        return tried, crossings, manual

    def layout(self, cand: Candidate, profile: Profile, crossings, manual, arcs):
        game = self.scenario.game
        if manual:
            return manual_schedule(manual, profile, crossings, arcs, game.p_low,
                                   game.t_exposure_s)
        return build_schedule(cand, profile, arcs, game.p_low)

    def try_candidate(self, cand: Candidate, profile: Profile, samples, crossings, manual
                      ) -> tuple[CandidateRecord, Plan | None]:
        """One candidate schedule laid out, solved, verified and refined."""
        t0 = time.perf_counter()
        schedule, ends = self.layout(cand, profile, crossings, manual, samples[3])
        result, steps = self.solve_candidate(schedule, ends, profile, samples)
        if not result.success:
            return CandidateRecord(cand.label, schedule.describe(), "failed", None, "none",
                                   time.perf_counter() - t0,
                                   [self.hardest] if self.hardest else []), None
        plan = self.refine(self.verify(schedule, result, steps))
        return CandidateRecord(cand.label, schedule.describe(), plan.result.status.value,
                               plan.result.objective, plan.verdict.label,
                               time.perf_counter() - t0, plan.verdict.reasons), plan

    def portable(self, plan: Plan) -> Plan:
        """``plan`` with nothing of CasADi in it (``restore`` undoes it): what a worker
        process sends back."""
        return dataclasses.replace(plan, scenario=None, world=None, stages=[], no_rules=None,
                                   result=plan.result.portable())

    def restore(self, plan: Plan) -> Plan:
        return dataclasses.replace(plan, scenario=self.scenario, world=self.world,
                                   stages=self.stages,
                                   result=ocp.restore(self.problem(plan.schedule), plan.result))

    def solve_candidate(self, schedule: Schedule, ends: list[float], profile: Profile,
                        samples) -> tuple[ocp.Result, list[str]]:
        t, x, u, _ = samples
        guess = guesses.split(schedule, t, x, u, profile.leg_ends, ends)
        tried: list[ocp.Result] = []

        def solve(problem, guess, label, **kwargs):
            tried.append(self.solve(problem, guess, label, **kwargs))
            return tried[-1]
        try:
            return continue_to_full_rules(lambda **kw: self.problem(schedule, **kw), solve,
                                          guess, ends, self.scenario.game.p_low,
                                          self.reporter.note,
                                          lambda r: self.meets_pd_limits(schedule, r))
        finally:
            # Failed, or the budget ran out between steps: the last step says what was hard.
            if tried and not tried[-1].success:
                self.hardest = self.hardest_radar(schedule, tried[-1])

    def meets_pd_limits(self, schedule: Schedule, result: ocp.Result,
                        per_interval: int = 4) -> bool:
        """Every stealth phase below the NLP's Pd bound and every exposure below p_high,
        with margin, at the nodes and between them (the full step's rows, and more)."""
        game = self.scenario.game
        for plan, ph in zip(schedule.phases, result.phases, strict=True):
            if plan.kind == PhaseKind.FREE:
                continue
            t = np.linspace(ph.t0, ph.tf, per_interval * len(ph.t) + 2)
            pd = self.world.detect(ph.state(t)).pd_network
            limit = stealth_pd_bound(game.p_low) if plan.kind == PhaseKind.STEALTH \
                else game.p_high
            if pd.max() >= limit - 1e-6:
                return False
        return True

    def verify(self, schedule: Schedule, result: ocp.Result, continuation: list[str],
               rules: bool = True) -> Plan:
        """Re-fly the plan densely, independently of the transcription, and judge it."""
        t0 = time.perf_counter()
        phases = flight_phases(schedule, result)
        states = lambda t: result.sol(t)[0]  # noqa: E731
        controls = planned_controls(result)
        track = resimulate(self.scenario, self.world, result.phases[0].x[:, 0], controls, phases,
                           restart=states)
        verdict = judge(self.scenario, track, phases, planned_states=states,
                        planned_controls=controls,
                        waypoint_tolerance_m=self.scenario.solver.waypoint_tolerance_m)
        self.record(StageRecord("verify", time.perf_counter() - t0, status=verdict.label,
                                detail="; ".join(verdict.reasons)))
        return Plan(self.scenario, self.world, schedule, result, verdict, track, phases,
                    self.weights, self.stages, [], list(continuation), rules)

    def refine(self, plan: Plan) -> Plan:
        """Mend the stray peak crossings of a lost plan; then, while it is still lost,
        refine the mesh where it failed its check, re-solve, re-check.

        Intervals holding a stealth violation are halved; intervals whose dynamics error
        estimate exceeds the tolerance get more nodes or are split (``ocp.refine_problem``).
        """
        rule = ocp.Refinement(tolerance=DYNAMICS_TOLERANCE, min_nodes=6,
                              max_nodes=max(self.scenario.solver.nodes_per_phase, 8))
        # Mended first: a stray crossing moves with each finer mesh rather than going
        # (corpus-33 lost after three rounds, its track 15.3, 15.1 and 15.0 s long;
        # mended first it won in 126 s of its 180).
        plan = self._mend_rounds(plan)
        for round_no in range(1, self.scenario.solver.mesh_max_rounds + 1):
            if plan.won:
                return plan
            bad = [t for a, b in plan.verdict.stealth_violations for t in (a, b)]
            halve = {ph.name: [t for t in bad if ph.t0 <= t <= ph.tf]
                     for ph in plan.result.phases}
            finer = ocp.refine_problem(plan.result.problem, plan.result, rule, halve)
            if finer is None:
                break
            refined = self._resolve(plan, plan.schedule, finer, plan.result,
                                    f"refine round {round_no}",
                                    f"mesh refined (round {round_no})", warm=True)
            if refined is None:
                break
            plan = refined
        return plan

    def _mend_rounds(self, plan: Plan) -> Plan:
        for round_no in range(1, MEND_ROUNDS + 1):
            mended = None if plan.won else self._mend_stray_crossings(plan)
            if mended is None:
                return plan
            # Started cold: warm, corpus-25's mended re-solve converged to a losing plan
            # in 533 iterations, where cold it won in 407.
            fixed = self._resolve(plan, *mended, f"mend round {round_no}",
                                  f"stray peak crossings mended (round {round_no})",
                                  warm=False)
            if fixed is None:
                return plan
            plan = fixed
        return plan

    def _resolve(self, plan: Plan, schedule: Schedule, problem: ocp.Problem, guess,
                 label: str, step: str, warm: bool) -> Plan | None:
        """``problem`` solved from ``guess`` and verified; None when the solve fails or
        the budget is spent (the plan at hand is kept: corpus-12's lost plan was dropped
        for "no plan" when a mend round found the budget spent)."""
        self.reporter.stage(label)
        try:
            result = self.solve(problem, guess, label, warm_start=warm)
        except BudgetSpent:
            return None
        if not result.success:
            return None
        return self.verify(schedule, result, plan.continuation + [step], plan.rules)

    def _mend_stray_crossings(self, plan: Plan):
        """(schedule, problem, guess) with the plan's stray peak crossings mended
        (``schedule.mend_stray_crossings``; a schedule without stealth phases has none),
        or None when it has none."""
        track, game = plan.track, self.scenario.game
        ends = [ph.tf for ph in plan.result.phases]
        mended = mend_stray_crossings(plan.schedule, ends, (track.t, track.phase_index,
                                      track.pd, track.azimuth_deg),
                                      quiet_arcs(self.world.rcs), game.p_low, game.t_loss_s,
                                      game.t_exposure_s)
        if mended is None:
            return None
        schedule, new_ends = mended
        # The plan is a polynomial on each interval of its mesh, kinked at the breaks:
        # sampled and re-interpolated it is no solution any more (corpus-12's started at
        # a primal infeasibility of 0.6, 3.6 on a new uniform mesh, against 1e-3 as it
        # is), so the new phases keep its breaks and nodes and start from it at them.
        old = [(ph.t0 + a * (ph.tf - ph.t0), ph.t0 + b * (ph.tf - ph.t0), n)
               for ph, spec in zip(plan.result.phases, plan.result.problem.phases, strict=True)
               for a, b, n in zip(spec.mesh.breaks[:-1], spec.mesh.breaks[1:], spec.mesh.nodes,
                                  strict=True)]
        problem = self.problem(schedule)
        spans = list(zip([0.0, *new_ends[:-1]], new_ends, strict=True))
        phases = [dataclasses.replace(ph, mesh=ocp.mesh_within(old, lo, hi, ph.mesh))
                  for ph, (lo, hi) in zip(problem.phases, spans, strict=True)]
        guess = {ph.name: plan.result.guess_for(ph, lo, hi)
                 for ph, (lo, hi) in zip(phases, spans, strict=True)}
        return schedule, dataclasses.replace(problem, phases=phases), guess

    def hardest_radar(self, schedule: Schedule, result: ocp.Result) -> str:
        """Which radar the failed plan's stealth phases fail most at their nodes: the
        highest Pd over p_low, or else the aspect furthest outside its sector."""
        p_low = self.scenario.game.p_low
        names = [r.name for r in self.world.radars]
        pd_worst, sector_worst = (0.0, ""), (0.0, "")
        for plan, ph in zip(schedule.phases, result.phases, strict=True):
            if plan.kind != PhaseKind.STEALTH:
                continue
            seen = self.world.detect(ph.x)
            for r, name in enumerate(names):
                peak = float(np.max(seen.pd[r]))
                if peak - p_low > pd_worst[0]:
                    pd_worst = (peak - p_low, f"hardest radar {name}: Pd {peak:.2f} over "
                                              f"p_low {p_low:g} in {ph.name}")
            aspect = np.arctan2(seen.sin_az, seen.cos_az)
            for sec in plan.sectors:
                out = float(np.degrees(beyond_arc(aspect[sec.radar], sec.centre_rad,
                                                  sec.half_rad).max()))
                if out > sector_worst[0]:
                    sector_worst = (out, f"hardest radar {names[sec.radar]}: aspect {out:.1f} "
                                         f"deg outside its quiet sector in {ph.name}")
        return pd_worst[1] or sector_worst[1]

    def diagnose(self) -> str:
        failed = [s for s in self.stages if s.status and s.status not in (
            "converged", "acceptable", "won", "lost")]
        last = failed[-1] if failed else None
        what = f"{last.name}: {last.status}" if last else "no candidate schedule could be solved"
        if last is not None and last.detail:
            what += f", worst: {last.detail}"
        if self.hardest:
            what += f"; {self.hardest}"
        # Every candidate can fail with time to spare: the budget is then not what ended it.
        # A solve stopped for time stops with the next iteration's time still left.
        left = self.remaining_s()
        spent = left <= 0 or (last is not None and last.status == "time_limit")
        when = "within the budget" if spent else f"with {left:.0f} s of the budget left"
        return (f"no plan found {when} ({what}); this is not a proof of infeasibility "
                "(docs/planner.md says what is)")


def manual_phases(scenario: Scenario) -> list[list[str]] | None:
    legs = [p.phases for p in scenario.route.points()[1:]]
    if all(kinds is None for kinds in legs):
        return None
    return [kinds or [PhaseKind.STEALTH] for kinds in legs]


def flight_phases(schedule: Schedule, result: ocp.Result) -> list[FlightPhase]:
    return [FlightPhase(plan.kind, plan.leg, ph.t0, ph.tf, ph.break_times)
            for plan, ph in zip(schedule.phases, result.phases, strict=True)]


def planned_controls(result: ocp.Result):
    return lambda t: aircraft_controls(result.sol(t)[1])
