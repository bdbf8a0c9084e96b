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
from radarplan.planning.stages.budget import Budget, StallWatch, iteration_cost_s
from radarplan.planning.stages.continuation import continue_to_full_rules
from radarplan.planning.stages.formulation import (
    aircraft_controls,
    build_problem,
    references,
    stealth_pd_bound,
)
from radarplan.planning.stages.mending import refine
from radarplan.planning.stages.profile import Profile, beyond_arc, profile_of, quiet_arcs
from radarplan.planning.stages.records import (
    BudgetSpent,
    CandidateRecord,
    Plan,
    Reporter,
    StageRecord,
)
from radarplan.planning.stages.schedule import (
    Candidate,
    build_schedule,
    find_crossings,
    manual_schedule,
    search_order,
)
from radarplan.planning.stages.starts import PROFILE_STEP_S
from radarplan.planning.stages.types import Sampled, Schedule
from radarplan.planning.verify import FlightPhase, judge, resimulate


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
        """One solve, given what is left of the budget, stopped early when it stalls (or,
        ``rough``, as soon as it has roughly settled).  Each iteration is charged its
        counted cost; one that would end past the budget is not begun.  Wall time bounds
        it only as the net (``solver.max_wall_time_s``, and what is left of the run's)."""
        solver = self.scenario.solver
        t0 = time.perf_counter()
        if self.remaining_s() <= 0:
            raise BudgetSpent(f"{self.budget_name()} spent before {label}")
        stall = StallWatch(rough=rough)
        over, charged = [], [0.0]

        def on_iteration(info):
            self.reporter.iteration({**info, "stage": label})
            cost = iteration_cost_s(info["kkt_nonzeros"])
            self.budget.charge(cost)
            charged[0] += cost
            stalled = stall.stalled(info)
            if self.remaining_s() < cost:
                over.append(True)
                return True
            if stall.settled:
                return ocp.ACCEPT   # verified like any plan, as every plan is
            return self.reporter.stopped() or stalled

        wall = max(self.budget.wall_left_s(), 1e-3)
        if solver.max_wall_time_s is not None:
            wall = min(wall, solver.max_wall_time_s)
        r = ocp.solve(problem, solver.method, guess=guess, tolerance=solver.tolerance,
                      max_iterations=solver.max_iterations, max_wall_time_s=wall,
                      on_iteration=on_iteration, cache=self.cache, **kwargs)
        status = "stalled" if stall.fired else "time_limit" if over else r.status.value
        if r.status == ocp.Status.TIME_LIMIT and not over:
            status = "wall_clock"
            self.budget.wall_fired = True
        self.record(StageRecord(label, time.perf_counter() - t0, r.stats.ipopt_s,
                                r.stats.build_s, r.stats.iterations, status,
                                detail=stall.why or r.worst_constraint,
                                reused=r.stats.reused == len(r.stats.rounds),
                                work_s=charged[0], **_size(r.stats)))
        if self.reporter.stopped():
            raise Interrupted(f"stopped during {label}")
        return r

    # -- the stages ----------------------------------------------------------------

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
        plan = refine(self, self.verify(schedule, result, steps))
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
        spent = left <= 0 or (last is not None and last.status in ("time_limit", "wall_clock"))
        when = "within the budget" if spent else f"with {left:.0f} s of the budget left"
        return (f"no plan found {when} ({what}); this is not a proof of infeasibility "
                "(docs/planner.md says what is)")


def _size(stats: ocp.SolveStats) -> dict:
    last = stats.rounds[-1] if stats.rounds else None
    return {} if last is None else {"variables": last.n_variables,
                                    "kkt_nonzeros": last.kkt_nonzeros}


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
