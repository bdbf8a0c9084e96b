"""A mission flown and re-planned in flight as threats appear (``radarplan simulate``).

The aircraft takes off with a plan against the radars known then, and flies it (the
verifier's re-simulation).  When a threat appears at time T, the rest of the mission is
re-planned from the state the current plan reaches at T + ``replan.deadline_s``, against
every radar then known, scheduled along the rest of the current plan; the re-plan is
flown from there only if it verified as won within the deadline (its planning budget)
and the flight so far followed by it wins too.  Otherwise the current plan is kept (or,
with ``replan.fallback_s``, a turn away is flown while the rest is re-planned from its
end), and the timeline says why.  The radar game carries over: a re-plan does not start
inside one of the current plan's own exposures, and its first exposure comes at least
t_loss after the last detection ended.  The flown mission is judged end to end, each
threat counted while it radiates.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from radarplan.inputs.scenario import PhaseKind, RadarSpec, Scenario, ThreatSpec
from radarplan.physics.models.radar import network_pd
from radarplan.physics.world import World, build_world
from radarplan.planning.stages.corridor import sampled, stealth_path
from radarplan.planning.stages.formulation import plan_controls
from radarplan.planning.stages.legs import shifted, start_at
from radarplan.planning.stages.pipeline import Options, Plan, PlanningError, Reporter, plan
from radarplan.planning.stages.receding import HorizonPlanner
from radarplan.planning.stages.types import PhasePlan, Sampled, Schedule
from radarplan.planning.verify import (
    FlightPhase,
    Track,
    Verdict,
    exposure_intervals,
    judge,
    radar_tracks,
)

# Keeps the re-plan's start clear of the sample where the detection it waited for ends.
AFTER_DETECTION_S = 0.5
KEEP_MARGIN_S = 10.0       # the plan is flown on until this long before the threat would see it
MIN_KEEP_S = 10.0          # and for at least this long, or not at all
LEAD_MARGIN_S = 1.0        # a running track is ended this long before t_exposure runs out
TAKEOVER_S = 5.0           # the rest of the route is flown from this long before a manoeuvre ends
MAX_HORIZONS = 5           # manoeuvres flown one after another for one threat at most
FALLBACK_MARGIN_S = 30.0   # the fallback is flown this far past the re-plan it waits for
# The fallback's holds: a speed error closes in about 10 s, a flight-path error in 2 s,
# an altitude error in 20 s at most HOLD_MAX_GAMMA_DEG of climb: gentle, well inside any
# load-factor envelope, and fast against a fallback of a minute or more.
HOLD_SPEED_S = 10.0
HOLD_GAMMA_S = 2.0
HOLD_ALTITUDE_S = 20.0
HOLD_MAX_GAMMA_DEG = 5.0
HOLD_SAMPLE_S = 0.25       # the closed loop's control history is kept this finely
HOLD_SEGMENT_S = 10.0      # and re-flown in pieces this long


@dataclass
class Flown:
    """One adopted plan, flown from mission time ``start_s``; its leg 0 is the
    scenario's leg ``first_leg``."""

    plan: Plan
    start_s: float
    first_leg: int
    kind: str = "plan"   # plan (to the route's end), manoeuvre (a horizon) or fallback


@dataclass
class Replan:
    event: str
    at_s: float            # when the threat appeared
    from_s: float          # the mission time the re-plan starts from
    latency_s: float       # its time on the simulated clock (replan.clock)
    iterations: int
    verdict: str           # won, lost, none (no plan)
    adopted: bool
    note: str = ""
    to_go_km: float | None = None
    to_go_s: float | None = None
    to_go_fuel_kg: float | None = None
    wall_s: float = 0.0    # the wall time it took here


@dataclass
class Mission:
    scenario: Scenario
    world: World                 # every radar and threat
    flown: list[Flown]
    replans: list[Replan]
    track: Track                 # the flown mission, threats counted while they radiate
    phases: list[FlightPhase]
    schedule: Schedule
    verdict: Verdict
    warnings: list[str] = field(default_factory=list)

    @property
    def won(self) -> bool:
        return self.verdict.won

    def as_plan(self) -> Plan:
        """The flown mission in the shape the result writers take (no objective value:
        each plan flown has its own)."""
        last = self.flown[-1].plan
        return Plan(self.scenario, self.world, self.schedule, None, self.verdict,
                    self.track, self.phases, last.weights, [s for f in self.flown
                                                            for s in f.plan.stages],
                    work_s=sum(f.plan.work_s for f in self.flown),
                    stopped_by=next((f.plan.stopped_by for f in self.flown
                                     if f.plan.stopped_by), ""))


def as_radar(threat: ThreatSpec) -> RadarSpec:
    return RadarSpec(**threat.model_dump(exclude={"appears_at_s", "disappears_at_s"}))


def known_at(scenario: Scenario, t: float) -> list[RadarSpec]:
    """The radars and the threats radiating at mission time ``t``."""
    return [*scenario.radars, *(as_radar(th) for th in scenario.threats if th.radiates(t))]


def with_radars(scenario: Scenario, radars: list[RadarSpec]) -> Scenario:
    return scenario.model_copy(update={"radars": radars, "threats": []})


def everything(scenario: Scenario) -> Scenario:
    """The scenario with its threats as radars (radars first): what the flight is judged
    against, each threat counted while it radiates."""
    return with_radars(scenario, [*scenario.radars, *map(as_radar, scenario.threats)])


def simulate(scenario: Scenario, reporter: Reporter | None = None,
             options: Options | None = None, takeoff: Plan | None = None) -> Mission:
    """Plan at take-off (or fly ``takeoff``, a plan of the radars known then), re-plan at
    every threat's appearance; judge the flight."""
    reporter = reporter or Reporter()
    base = options or Options()
    judged = everything(scenario)
    world_all = build_world(judged)
    first = with_radars(scenario, known_at(scenario, 0.0))
    if takeoff is None:
        reporter.stage("plan at take-off")
        takeoff = plan(first, build_world(first), _options(base, reporter))
    flown = [Flown(takeoff, 0.0, 0)]
    replans, warnings = [], []
    horizon = _horizon_planner(scenario, first, max(1, len(scenario.threats)), flown[0]) \
        if scenario.replan.horizon_s > 0 else None
    for threat in sorted(scenario.threats, key=lambda th: th.appears_at_s):
        end = _end_s(flown[-1])
        if threat.appears_at_s <= 0.0:
            continue   # known at take-off
        if threat.appears_at_s >= end:
            warnings.append(f"threat {threat.name!r} appears at {threat.appears_at_s:g} s, "
                            f"after the mission ends ({end:.0f} s)")
            continue
        if horizon is not None:
            records, failed = _receding(scenario, flown, threat, base, reporter, horizon)
            replans += records
        else:
            failed, adopted = _replan(scenario, world_all, flown, threat.name,
                                      threat.appears_at_s, base, reporter)
            replans.append(failed)
            if adopted is not None:
                flown.append(adopted)
                failed = None
        if failed is not None and scenario.replan.fallback_s > 0 and \
                failed.from_s < end - 1.0:
            replans += _fall_back(scenario, flown, threat, failed, base, reporter)
    track, phases, schedule = stitch(scenario, world_all, flown)
    verdict = judge(judged, track, phases,
                    waypoint_tolerance_m=scenario.solver.waypoint_tolerance_m)
    return Mission(scenario, world_all, flown, replans, track, phases, schedule, verdict,
                   warnings)


def _horizon_planner(scenario: Scenario, known: Scenario, slots: int,
                     along: Flown | None = None) -> HorizonPlanner:
    """The horizon NLP for the radars of ``known`` and ``slots`` threat slots, built by
    one solve along the plan ``along`` (before take-off) when one is given."""
    world = build_world(known)
    planner = HorizonPlanner(known, world, slots=slots, horizon_s=scenario.replan.horizon_s)
    if along is not None and world.terrain is None:
        path = ahead(along, along.start_s)
        planner.solve(path.x[:, 0], list(world.radars), path)
    return planner


def _receding(scenario: Scenario, flown: list[Flown], threat: ThreatSpec, base: Options,
              reporter, planner: HorizonPlanner) -> tuple[list[Replan], Replan | None]:
    """Horizon manoeuvres, each verified before it is flown, while the rest of the route
    is re-planned from each one's end in the time it is flown; the records, and the
    first one if no manoeuvre could be flown (the caller's fallback)."""
    appear, spec = threat.appears_at_s, scenario.replan
    known = known_scenario(scenario, appear)
    world_known = world_of(known)
    radars = list(build_world(with_radars(scenario, known_at(scenario, appear))).radars)
    radiating = [th for th in known.threats if th.radiates(appear)]
    new = [len(scenario.radars) + k for k, th in enumerate(radiating) if th.name == threat.name]
    if len(radars) > planner.n_radars or planner.world.terrain is not None:
        planner = _horizon_planner(scenario, with_radars(scenario, known_at(scenario, appear)),
                                   slots=0)   # built at its first solve
    original = flown[-1]
    start, deadline, records = appear + spec.deadline_s, spec.deadline_s, []

    def rest_from(at: float, since: float, latency: float) -> float | None:
        """The rest of the route planned from ``at`` in the time left before it (the
        next step's deadline kept back); the time that re-plan left unused, or None when
        it is flown."""
        budget = max(at - since - latency - spec.deadline_s, 1.0)
        rest, adopted = _replan(scenario, world_known, flown, threat.name, appear, base,
                                reporter, at_s=at, budget_s=budget)
        rest.event = f"{threat.name} (rest of the route)"
        records.append(rest)
        if adopted is not None:
            flown.append(adopted)
            return None
        return budget - rest.latency_s

    while True:
        # The plan is flown on while the rest is planned, as long as the threat does not
        # see it; then a manoeuvre.
        kept, at = _keep(known, world_known, flown, start, threat, planner.horizon_s)
        if kept is None:
            break
        records.append(kept)
        if rest_from(at, start, kept.latency_s) is None:
            return records, None
        start = at
    for step in range(MAX_HORIZONS):
        if start >= _end_s(flown[-1]) - 1.0:
            break
        record, move = _manoeuvre(known, world_known, flown, original, start, radars, new,
                                  planner, deadline, threat.name, appear, reporter)
        records.append(record)
        if move is None:
            return records, record if step == 0 else None
        flown.append(move)
        # The rest takes over a little before the manoeuvre ends; it is planned while the
        # manoeuvre is flown, and the next manoeuvre in what time is left after it.
        at = start + float(move.plan.track.t[-1]) - TAKEOVER_S
        unused = rest_from(at, start, record.latency_s)
        if unused is None:
            return records, None
        start, deadline = at, max(spec.deadline_s, unused)
    return records, None


def _keep(known: Scenario, world_known: World, flown: list[Flown], start: float,
          threat: ThreatSpec, horizon_s: float) -> tuple[Replan | None, float | None]:
    """The cheapest manoeuvre: the plan flown on, when the new threat does not see it for
    a while.  Until ``KEEP_MARGIN_S`` before it would (half a horizon at most: a re-plan
    started nearer the threat fails more often), if the flight so far and that stretch
    verify; the record and when the rest takes over."""
    t0 = time.perf_counter()
    game = known.game
    track, _, _ = stitch(known, world_known, flown)
    k = len(known.radars) + [th.name for th in known.threats].index(threat.name)
    ahead_ = track.t >= start
    seen = np.flatnonzero(ahead_ & (track.pd[k] > game.p_low))
    first = float(track.t[seen[0]]) if seen.size else float(track.t[-1])
    at = min(start + 0.5 * horizon_s, first - KEEP_MARGIN_S)
    if at - start < MIN_KEEP_S:
        return None, None
    verdict = judge_flight(known, world_known, flown, reached=False, until=at)
    if not verdict.won:
        return None, None
    note = (f"the plan flown on for {at - start:.0f} s (the threat would see it from "
            f"{first:.0f} s) while the rest is re-planned")
    # Counted, it costs nothing: no solve, only the verifier's check.
    wall = time.perf_counter() - t0
    return Replan(f"{threat.name} (plan kept)", threat.appears_at_s, start,
                  _latency(known, 0.0, wall), 0, "held", True, note,
                  to_go_s=at - start, wall_s=wall), at


def _manoeuvre(known: Scenario, world_known: World, flown: list[Flown], original: Flown,
               start: float, radars: list, new: list[int], planner: HorizonPlanner,
               deadline: float, event: str, appear: float, reporter
               ) -> tuple[Replan, Flown | None]:
    """One horizon manoeuvre from where the flight is at ``start``, solved and verified
    (with the flight so far) within ``deadline``; its record, and the manoeuvre if flown."""
    reporter.stage(f"horizon manoeuvre at {start:.1f} s ({event} appeared at {appear:g} s)")
    t0 = time.perf_counter()
    current = flown[-1]
    x0, running, lead_max, lead_in = _situation(known, world_known, flown, start)
    record = Replan(f"{event} (horizon)", appear, start, 0.0, 0, "none", False)
    if running is not None and lead_max <= 0.0:
        record.note = (f"a track held since {running[0]:.1f} s cannot end within t_exposure "
                       "by then: no manoeuvre")
        return record, None
    course = _course(known, world_known, current, start, x0, known_at(known, appear))
    leg = _leg_at(current, start)
    weights = current.plan.weights
    adopted: list[Flown] = []

    def accept(m) -> bool:
        flight, phases = m.flight(known, world_known, leg)
        schedule = Schedule([PhasePlan(ph.kind, leg, ph.tf - ph.t0) for ph in phases])
        move = Flown(Plan(known, world_known, schedule, m.result, None, flight, phases,
                          weights), start, leg, "manoeuvre")
        verdict = judge_flight(known, world_known, [*flown, move], reached=False)
        move.plan.verdict = verdict
        if verdict.won:
            adopted.append(move)
        else:
            record.note = _join(record.note, "manoeuvre rejected by the verifier: " +
                                "; ".join(verdict.reasons))
        return verdict.won

    m = planner.solve(x0, radars, _reference(original, x0), course=course, new=new,
                      lead_max_s=lead_max, lead_in_s=lead_in, deadline_s=deadline,
                      wall=known.replan.clock == "wall", accept=accept)
    record.wall_s = time.perf_counter() - t0
    record.latency_s = _latency(known, planner.work_s, record.wall_s)
    if m is None:
        record.note = _join(record.note, "no manoeuvre verified within the deadline" +
                            (f" (last solve: {planner.last_status})" if planner.last_status
                             else ""))
        return record, None
    record.iterations = m.iterations
    record.verdict = "held"
    move = adopted[-1]
    record.to_go_s = float(move.plan.track.t[-1])
    record.to_go_km = float(move.plan.track.distance_m[-1] / 1e3)
    record.to_go_fuel_kg = float(move.plan.track.fuel_kg[-1])
    if record.latency_s > deadline:
        record.note = _join(record.note, f"manoeuvre took {record.latency_s:.2f} s, over "
                                         f"the {deadline:g} s deadline: not flown")
        return record, None
    record.adopted = True
    record.note = _join(record.note, "swept the threat across an RCS peak" if m.swept
                        else "stealthy throughout")
    return record, move


def _situation(known: Scenario, world_known: World, flown: list[Flown], start: float):
    """Where the flight is at ``start`` and what holds it: the state, the track running
    then (or None), how long an exposure may still last, and how long since the last
    detection ended counts toward t_loss."""
    game = known.game
    track, _, _ = stitch(known, world_known, flown)
    so_far = track.t <= start
    detections = exposure_intervals(track.t[so_far], track.pd_network[so_far], game.p_low)
    held = radar_tracks(detections, game.t_loss_s)
    x0 = np.array([np.interp(start, track.t, row) for row in track.x])
    running = held[-1] if held and world_known.detect(x0[:, None]).pd_network[0] > game.p_low \
        else None
    lead_max = 0.0 if running is None else game.t_exposure_s - (start - running[0]) - LEAD_MARGIN_S
    ended = [b for a, b in detections if b < start]
    lead_in = max(game.t_loss_s - (start - ended[-1]), 0.0) if ended else 0.0
    return x0, running, lead_max, lead_in


def _course(known: Scenario, world_known: World, current: Flown, start: float,
            x0: np.ndarray, radars: list[RadarSpec]) -> Sampled | None:
    """The shortest stealthy grid route from the aircraft along the rest of the route,
    against every radar known: the corridor the rest will be planned in."""
    rest, _ = remainder(known, current, start, radars)
    legs = stealth_path(rest, world_known)
    if legs is None:
        return None
    return sampled(legs, float(x0[3]))


def _reference(original: Flown, x0: np.ndarray) -> Sampled:
    """The plan being replaced, from its point nearest the aircraft on."""
    tr = original.plan.track
    k = int(np.argmin(np.hypot(tr.x[0] - x0[0], tr.x[1] - x0[1])))
    return ahead(original, original.start_s + float(tr.t[k]))


def _leg_at(current: Flown, t: float) -> int:
    p = current.plan
    rel = t - current.start_s
    k = int(np.clip(np.searchsorted([ph.t0 for ph in p.phases], rel, side="right") - 1, 0,
                    len(p.phases) - 1))
    return current.first_leg + p.phases[k].leg


def _fall_back(scenario: Scenario, flown: list[Flown], threat: ThreatSpec, failed: Replan,
               base: Options, reporter) -> list[Replan]:
    """When no re-plan is ready: unless the current plan still wins against what is known,
    fly the fallback turn from where the re-plan would have started, and re-plan the rest
    from the turn's end meanwhile (its duration is that re-plan's budget)."""
    known = known_scenario(scenario, threat.appears_at_s)
    world = world_of(known)
    if judge_flight(known, world, flown).won:
        failed.note = _join(failed.note, "the current plan still wins: flown on")
        return []
    turn = fallback(known, world, flown[-1], failed.from_s, threat)
    if turn is None:
        failed.note = _join(failed.note, "no fallback turn flown: it would leave the "
                                         "aircraft's envelope")
        return []
    flown.append(turn)
    span = scenario.replan.fallback_s
    failed.note = _join(failed.note, f"fallback turn flown for {span:g} s")
    record, adopted = _replan(scenario, world, flown, threat.name, threat.appears_at_s,
                              base, reporter, at_s=failed.from_s + span, budget_s=span)
    record.event = f"{threat.name} (after the fallback turn)"
    if adopted is not None:
        flown.append(adopted)
    else:
        record.note = _join(record.note, "no re-plan after the fallback: the flight ends there")
    return [record]


def fallback(scenario: Scenario, world: World, current: Flown, start_s: float,
             threat: ThreatSpec) -> Flown | None:
    """A level turn at 80 % of the lateral load limit, then straight on, for
    ``replan.fallback_s`` seconds from where ``current`` is at ``start_s``: to the heading
    whose straight flight the known radars see least (time above p_low first, then the
    highest network Pd; ties to the one that opens the range from ``threat`` most).
    Speed and altitude are held by feedback, so a long fallback does not drift out of
    the envelope; one that would leave it anyway (None) is not flown."""
    from radarplan.physics.models.aircraft import G0
    from radarplan.planning.verify import envelope_problems, resimulate

    p = current.plan
    rel = start_s - current.start_s
    x0 = np.array([np.interp(rel, p.track.t, row) for row in p.track.x])
    turn = math.remainder(_quietest_heading(scenario, world, x0, threat) - x0[4], 2 * math.pi)
    u = scenario.uav
    n_y = 0.8 * (u.n_y_max if turn > 0 else u.n_y_min)
    rate = G0 * n_y / (x0[3] * math.cos(x0[5]))
    turning = abs(turn / rate)
    # Flown on a little past the re-plan's start, which lies inside it.
    span = scenario.replan.fallback_s + FALLBACK_MARGIN_S
    controls = _holding_controls(scenario, x0, n_y, turning, span)
    k = int(np.clip(np.searchsorted([ph.t0 for ph in p.phases], rel, side="right") - 1, 0,
                    len(p.phases) - 1))
    leg = current.first_leg + p.phases[k].leg
    # Short control segments keep the re-flight's polynomial fit of the feedback exact.
    breaks = sorted({*np.arange(HOLD_SEGMENT_S, span, HOLD_SEGMENT_S).tolist(),
                     *([turning] if turning < span else [])})
    phases = [FlightPhase(PhaseKind.STEALTH, 0, 0.0, span, tuple(breaks))]
    track = resimulate(scenario, world, x0, controls, phases)
    if envelope_problems(scenario, track):
        return None
    schedule = Schedule([PhasePlan(PhaseKind.STEALTH, 0, span)])
    turned = Plan(scenario, world, schedule, None, None, track, phases, p.weights)
    return Flown(turned, start_s, leg, "fallback")


def _holding_controls(scenario: Scenario, x0: np.ndarray, n_y: float, turning: float,
                      span: float):
    """controls(t) of the fallback: ``n_y`` until ``turning``, then none; n_x and n_h from
    a speed and altitude hold (first-order loops of HOLD_SPEED_S, HOLD_GAMMA_S and
    HOLD_ALTITUDE_S), flown once here in closed loop and handed on as a time history."""
    from scipy.integrate import solve_ivp

    from radarplan.physics.models.aircraft import G0

    u = scenario.uav
    margin = 0.1 * (u.altitude_max_m - u.altitude_min_m)
    h_ref = float(np.clip(x0[2], u.altitude_min_m + margin, u.altitude_max_m - margin))
    v_ref = float(np.clip(x0[3], u.speed_min_mps + 0.1 * (u.speed_max_mps - u.speed_min_mps),
                          u.speed_max_mps - 0.1 * (u.speed_max_mps - u.speed_min_mps)))
    lo = np.array([u.n_x_min, u.n_y_min, u.n_h_min])
    hi = np.array([u.n_x_max, u.n_y_max, u.n_h_max])
    climb = math.radians(HOLD_MAX_GAMMA_DEG)

    def law(t, x):
        gamma_cmd = float(np.clip((h_ref - x[2]) / (x[3] * HOLD_ALTITUDE_S), -climb, climb))
        cmd = np.array([math.sin(x[5]) + (v_ref - x[3]) / (G0 * HOLD_SPEED_S),
                        n_y if t < turning else 0.0,
                        math.cos(x[5]) + x[3] * (gamma_cmd - x[5]) / (G0 * HOLD_GAMMA_S)])
        return np.clip(cmd, lo, hi)

    def rates(t, x):
        n_x, n_yy, n_h = law(t, x)
        v, chi, gam = x[3], x[4], x[5]
        return [v * math.cos(gam) * math.cos(chi), v * math.cos(gam) * math.sin(chi),
                v * math.sin(gam), G0 * (n_x - math.sin(gam)),
                G0 * n_yy / (v * math.cos(gam)), G0 * (n_h - math.cos(gam)) / v]

    times = np.arange(0.0, span + HOLD_SAMPLE_S, HOLD_SAMPLE_S)
    flown = solve_ivp(rates, (0.0, times[-1]), x0, t_eval=times, max_step=HOLD_SAMPLE_S,
                      rtol=1e-8, atol=1e-6)
    samples = np.column_stack([law(t, x) for t, x in zip(flown.t, flown.y.T, strict=True)])

    def controls(t):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.vstack([np.interp(t, flown.t, row) for row in samples])
        out[1] = np.where(t < turning, n_y, 0.0)   # the turn's edge stays sharp
        return out

    return controls


def _quietest_heading(scenario: Scenario, world: World, x0: np.ndarray,
                      threat: ThreatSpec, step_deg: float = 5.0) -> float:
    headings = np.radians(np.arange(0.0, 360.0, step_deg))
    t = np.arange(0.0, scenario.replan.fallback_s + FALLBACK_MARGIN_S, 1.0)
    h, tt = np.meshgrid(headings, t, indexing="ij")
    states = np.zeros((6, h.size))
    states[0] = x0[0] + x0[3] * tt.ravel() * np.cos(h.ravel())
    states[1] = x0[1] + x0[3] * tt.ravel() * np.sin(h.ravel())
    states[2], states[3], states[4] = x0[2], x0[3], h.ravel()
    pd = world.detect(states).pd_network.reshape(h.shape)
    seen = (pd > scenario.game.p_low).sum(axis=1)
    away = -np.cos(headings - math.atan2(threat.y_km * 1e3 - x0[1], threat.x_km * 1e3 - x0[0]))
    best = np.lexsort((-away, pd.max(axis=1), seen))[0]
    return float(headings[best])


def known_scenario(scenario: Scenario, t: float) -> Scenario:
    """The scenario with the threats that have appeared by ``t`` only."""
    return scenario.model_copy(update={"threats": [th for th in scenario.threats
                                                   if th.appears_at_s <= t]})


def world_of(scenario: Scenario) -> World:
    """The world of every radar and threat of ``scenario`` (radars first)."""
    return build_world(everything(scenario))


def judge_flight(scenario: Scenario, world_all: World, flown: list[Flown],
                 reached: bool = True, until: float = math.inf) -> Verdict:
    """The verifier's verdict on the plans flown one after the other, every radar and
    threat counted while it radiates (``reached`` False: the flight so far, ``until``
    a mission time)."""
    track, phases, _ = stitch(scenario, world_all, flown, until)
    return judge(everything(scenario), track, phases,
                 waypoint_tolerance_m=scenario.solver.waypoint_tolerance_m, reached=reached)


def _options(base: Options, reporter, lead_in_s: float = 0.0,
             source: Sampled | None = None) -> Options:
    return Options(rules=base.rules, weights=base.weights, candidate_budget=base.candidate_budget,
                   reporter=reporter, cache=base.cache, lead_in_s=lead_in_s, source=source)


def _latency(scenario: Scenario, work_s: float, wall_s: float) -> float:
    """A re-plan's time on the simulated clock (``replan.clock``)."""
    return wall_s if scenario.replan.clock == "wall" else work_s


def _end_s(f: Flown) -> float:
    return f.start_s + float(f.plan.track.t[-1])


def _replan(scenario: Scenario, world_all: World, flown: list[Flown], event: str,
            appear: float, base: Options, reporter, offline: bool = False,
            at_s: float | None = None, budget_s: float | None = None
            ) -> tuple[Replan, Flown | None]:
    """A re-plan for threats that appeared at ``appear``: in flight, from where the plan
    is ``replan.deadline_s`` later (or at ``at_s``), within that time (or ``budget_s``);
    ``offline``, from ``appear`` itself, within the planning budget.  Judged, before it
    is flown, with what is known at ``appear``."""
    deadline = scenario.replan.deadline_s if budget_s is None else budget_s
    scenario = known_scenario(scenario, appear)
    world_all = world_of(scenario)
    due = appear if offline else appear + scenario.replan.deadline_s if at_s is None else at_s
    start, note, lead_in = _replan_start(scenario, world_all, flown, appear, due)
    current = flown[-1]
    if start >= _end_s(current) - 1.0:
        return Replan(event, appear, start, 0.0, 0, "none", False,
                      "the mission ends before a re-plan could take over"), None
    rest, first_leg = remainder(scenario, current, start, known_at(scenario, appear))
    if not offline:
        # A re-plan later than the deadline is not flown: it gets no more time than that;
        # and its candidates are solved in process unless asked otherwise: a worker takes
        # seconds to start (imports, world, NLP build), a re-plan aims at one.
        rest = rest.model_copy(update={"solver": rest.solver.model_copy(update={
            "planning_budget_s": min(rest.solver.planning_budget_s, deadline),
            "candidate_jobs": rest.solver.candidate_jobs or 1})})
    reporter.stage(f"re-plan at {start:.1f} s ({event} appeared at {appear:g} s)")
    t0 = time.perf_counter()
    try:
        path = ahead(current, start)
        legs = len(rest.route.points()) - 1
        # Scheduled along the plan being flown when that plan flies the rest of the route
        # (a horizon manoeuvre does not: the rest is then planned afresh).
        along = len(path.leg_ends) == legs and current.kind == "plan"
        new = plan(rest, build_world(rest), _options(base, reporter, lead_in,
                                                     path if along else None))
    except PlanningError as exc:
        wall = time.perf_counter() - t0
        return Replan(event, appear, start, _latency(scenario, exc.work_s, wall), 0, "none",
                      False, _join(note, f"no plan: {exc}; current plan kept"),
                      wall_s=wall), None
    wall = time.perf_counter() - t0
    latency = _latency(scenario, new.work_s, wall)
    record = Replan(event, appear, start, latency,
                    sum(s.iterations for s in new.stages), new.verdict.label, False, note,
                    float(new.track.distance_m[-1] / 1e3), float(new.track.t[-1]),
                    float(new.track.fuel_kg[-1]), wall_s=wall)
    if not new.won:
        record.note = _join(note, "re-plan lost: " + "; ".join(new.verdict.reasons) +
                            "; current plan kept")
        return record, None
    if latency > deadline and not offline:
        record.note = _join(note, f"re-plan took {latency:.1f} s, over the {deadline:g} s "
                                  "deadline: current plan kept")
        return record, None
    # The re-plan's own verdict knows nothing of the detections before it: the flight so
    # far and the re-plan are judged together before it is flown.
    adopted = Flown(new, start, first_leg)
    joined = judge_flight(scenario, world_all, [*flown, adopted])
    if not joined.won:
        record.note = _join(note, "with the flight so far the re-plan loses: " +
                            "; ".join(joined.reasons) + "; current plan kept")
        return record, None
    record.adopted = True
    return record, adopted


def _replan_start(scenario: Scenario, world_all: World, flown: list[Flown], appear: float,
                  due: float) -> tuple[float, str, float]:
    """When a re-plan due at ``due`` takes over (after a detection the new threats make
    has ended), why so, and how long since the last detection counts toward t_loss."""
    start, note = due, ""
    track, _, _ = stitch(scenario, world_all, flown)
    detections = exposure_intervals(track.t, track.pd_network, scenario.game.p_low)
    # A detection the current plan flies into on its own (one of its exposures, within
    # t_exposure) is left to it; one the new threats make is the re-plan's to end.
    older = np.array([1.0] * len(scenario.radars) + [float(th.appears_at_s < appear)
                                                     for th in scenario.threats])
    own = exposure_intervals(track.t, network_pd(track.pd * older[:, None]),
                             scenario.game.p_low)
    inside = [b for a, b in own if a <= start <= b]
    if inside:
        start = inside[0] + AFTER_DETECTION_S
        note = f"waited for the detection running at {due:.1f} s to end"
    last_end = max((b for a, b in detections if b <= start), default=None)
    lead_in = 0.0 if last_end is None else max(scenario.game.t_loss_s - (start - last_end), 0.0)
    return start, note, lead_in


def _join(a: str, b: str) -> str:
    return f"{a}; {b}" if a else b


def remainder(scenario: Scenario, current: Flown, start_s: float,
              radars: list[RadarSpec]) -> tuple[Scenario, int]:
    """The rest of the mission from where ``current`` is at ``start_s`` (its whole state
    fixed), against ``radars``; and the scenario leg its first leg is."""
    p = current.plan
    t = start_s - current.start_s
    x = np.array([np.interp(t, p.track.t, p.track.x[k]) for k in range(6)])
    k = int(np.clip(np.searchsorted([ph.t0 for ph in p.phases], t, side="right") - 1, 0,
                    len(p.phases) - 1))
    leg = current.first_leg + p.phases[k].leg
    route = scenario.route
    begin = start_at(scenario, route.start.name, x)
    ahead = [w.model_copy(update={"phases": None, "arrival_max_s": shifted(w.arrival_max_s,
                                                                             start_s)})
             for w in route.waypoints[leg:]]
    end = route.end.model_copy(update={"phases": None, "arrival_max_s": shifted(
        route.end.arrival_max_s, start_s)})
    rest = route.model_copy(update={"start": begin, "waypoints": ahead, "end": end,
                                    "max_duration_s": shifted(route.max_duration_s,
                                                               start_s)})
    return with_radars(scenario, radars).model_copy(update={"route": rest}), leg


def ahead(current: Flown, start_s: float) -> Sampled:
    """The rest of the plan being flown, from mission time ``start_s``: what a re-plan
    schedules along and starts from (the warm start), on the re-plan's clock."""
    p, tr = current.plan, current.plan.track
    rel = start_s - current.start_s
    later = tr.t > rel + 1e-6
    here = np.array([[np.interp(rel, tr.t, row)] for row in np.vstack([tr.x, tr.u])])
    x = np.hstack([here[:6], tr.x[:, later]])
    u = plan_controls(np.hstack([here[6:], tr.u[:, later]]))
    legs = sorted({ph.leg for ph in p.phases})
    ends = [max(ph.tf for ph in p.phases if ph.leg == leg) - rel for leg in legs]
    return Sampled(np.concatenate([[0.0], tr.t[later] - rel]), x, u, [e for e in ends if e > 0])


def stitch(scenario: Scenario, world_all: World, flown: list[Flown], until: float = math.inf
           ) -> tuple[Track, list[FlightPhase], Schedule]:
    """The flight of each adopted plan until the next takes over (the last until
    ``until``), on mission time, with every radar's Pd (a threat's zero while it does not
    radiate)."""
    ts, xs, us, fuel, dist, index, ends, seams = [], [], [], [], [], [], [], []
    phases: list[FlightPhase] = []
    plans: list[PhasePlan] = []
    fuel0 = dist0 = 0.0
    for i, f in enumerate(flown):
        tr = f.plan.track
        last = i + 1 == len(flown)
        rel = (until if last else flown[i + 1].start_s) - f.start_s
        keep = tr.t <= rel if last else tr.t < rel
        first_phase = len(phases)
        for k, ph in enumerate(f.plan.phases):
            if ph.t0 >= rel - 1e-9:
                break
            cut = ph.tf > rel
            tf = min(ph.tf, rel)
            phases.append(FlightPhase(ph.kind, f.first_leg + ph.leg, f.start_s + ph.t0,
                                      f.start_s + tf, tuple(f.start_s + b for b in ph.breaks
                                                            if b < tf)))
            plans.append(PhasePlan(ph.kind, f.first_leg + ph.leg, tf - ph.t0))
            ends.append(np.array([np.interp(rel, tr.t, tr.x[j]) for j in range(6)]) if cut
                        else tr.end_states[:, k])
        ts.append(f.start_s + tr.t[keep])
        xs.append(tr.x[:, keep])
        us.append(tr.u[:, keep])
        fuel.append(fuel0 + tr.fuel_kg[keep])
        dist.append(dist0 + tr.distance_m[keep])
        index.append(first_phase + tr.phase_index[keep])
        seams += list(tr.seams_m)
        if i + 1 < len(flown):
            fuel0 += float(np.interp(rel, tr.t, tr.fuel_kg))
            dist0 += float(np.interp(rel, tr.t, tr.distance_m))
    t, x = np.concatenate(ts), np.hstack(xs)
    seen = world_all.detect(x)
    pd = seen.pd * _radiating(scenario, t)
    track = Track(t=t, x=x, u=np.hstack(us), pd_network=network_pd(pd), pd=pd,
                  rcs_dbsm=seen.rcs_dbsm, azimuth_deg=_azimuth(seen),
                  fuel_kg=np.concatenate(fuel), distance_m=np.concatenate(dist),
                  phase_index=np.concatenate(index), end_states=np.column_stack(ends),
                  seams_m=tuple(seams), kinds=tuple(ph.kind for ph in phases))
    return track, phases, Schedule(plans)


def _radiating(scenario: Scenario, t: np.ndarray) -> np.ndarray:
    """(radars + threats, n): 1 where each radiates at ``t``."""
    rows = [np.ones_like(t) for _ in scenario.radars]
    for th in scenario.threats:
        on = t >= th.appears_at_s
        if th.disappears_at_s is not None:
            on &= t < th.disappears_at_s
        rows.append(on.astype(float))
    return np.vstack(rows) if rows else np.zeros((0, t.size))


def _azimuth(seen) -> np.ndarray:
    from radarplan.physics.models.geometry import azimuth_deg
    return azimuth_deg(seen.cos_az, seen.sin_az)


REPLAN_COLUMNS = ("event", "at_s", "from_s", "latency_s", "iterations", "verdict", "adopted",
                  "to_go_km", "to_go_s", "to_go_fuel_kg", "note")


def write_replans(mission: Mission, path) -> None:
    """replans.csv: one row per threat that called for a re-plan."""
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(REPLAN_COLUMNS)
        for r in mission.replans:
            w.writerow([r.event, f"{r.at_s:.3f}", f"{r.from_s:.3f}", f"{r.latency_s:.3f}",
                        r.iterations, r.verdict, str(r.adopted).lower(),
                        *("" if v is None else f"{v:.3f}" for v in (r.to_go_km, r.to_go_s,
                                                                   r.to_go_fuel_kg)),
                        r.note])


def stored_flight(scenario: Scenario, world: World, columns: dict) -> Flown:
    """A stored result's flight (trajectory.csv's columns) as a plan being flown."""
    t = np.asarray(columns["time_s"], dtype=float)
    x = np.vstack([columns["x_km"] * 1e3, columns["y_km"] * 1e3, columns["h_m"],
                   columns["v_mps"], np.unwrap(np.radians(columns["heading_deg"])),
                   np.radians(columns["gamma_deg"])]).astype(float)
    u = np.vstack([columns["n_x_g"], columns["n_y_g"], columns["n_h_g"]]).astype(float)
    names = list(columns["phase"])
    starts = [0] + [i for i in range(1, len(names)) if names[i] != names[i - 1]]
    bounds = starts[1:] + [len(names) - 1]
    phases = [FlightPhase(PhaseKind(str(columns["phase_kind"][a])),
                          int(columns["leg"][a]) - 1, float(t[a]), float(t[b]))
              for a, b in zip(starts, bounds, strict=True)]
    index = np.searchsorted(starts, np.arange(t.size), side="right") - 1
    track = Track(t=t, x=x, u=u, pd_network=np.zeros(t.size), pd=np.zeros((0, t.size)),
                  rcs_dbsm=np.zeros((0, t.size)), azimuth_deg=np.zeros((0, t.size)),
                  fuel_kg=np.asarray(columns["fuel_kg"], dtype=float),
                  distance_m=np.asarray(columns["distance_km"], dtype=float) * 1e3,
                  phase_index=index, end_states=x[:, bounds],
                  kinds=tuple(ph.kind for ph in phases))
    schedule = Schedule([PhasePlan(ph.kind, ph.leg, ph.tf - ph.t0) for ph in phases])
    stored = Plan(scenario, world, schedule, None, None, track, phases,
                  scenario.objective.resolved())
    return Flown(stored, 0.0, 0)


def replan_stored(scenario: Scenario, columns: dict, at_s: float,
                  threats: list[ThreatSpec], reporter: Reporter | None = None) -> Mission:
    """One re-plan of a stored flight from its state at ``at_s``, against the radars
    known then and ``threats`` (learnt of at ``at_s``), within the planning budget; the
    flight judged as flown: the stored plan until ``at_s``, the re-plan after if it won."""
    reporter = reporter or Reporter()
    scenario = scenario.model_copy(update={"threats": [*scenario.threats, *threats]})
    judged = everything(scenario)
    world_all = build_world(judged)
    flown = [stored_flight(scenario, world_all, columns)]
    record, adopted = _replan(scenario, world_all, flown, ", ".join(th.name for th in threats),
                              at_s, Options(), reporter, offline=True)
    if adopted is not None:
        flown.append(adopted)
    track, phases, schedule = stitch(scenario, world_all, flown)
    verdict = judge(judged, track, phases,
                    waypoint_tolerance_m=scenario.solver.waypoint_tolerance_m)
    return Mission(scenario, world_all, flown, [record], track, phases, schedule, verdict)
