"""Independent check of a plan: dense re-simulation and the radar-game verdict.

Nothing here uses the transcription: the controls are taken as functions of time,
clipped to the aircraft's limits (it cannot fly beyond them), and integrated by CVODES at
tight tolerances, one mesh interval at a time so no step straddles a control
discontinuity; controls that stall the aircraft, so the integrator gives up, make a lost
plan.  Each phase is flown from the plan's state at its start (as
Dymos' simulate() does): flown open loop for an hour, the neutral speed and flight-path
modes of the point mass carry any plan kilometres off, so drift is checked where it
arises, at each seam between phases, against the waypoint tolerance.  The radar rules
are then checked on the network Pd sampled densely along the re-simulated flight.
"""

from __future__ import annotations

import functools
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from radarplan.inputs.scenario import PhaseKind, Scenario
from radarplan.physics.models.aircraft import G0, dynamics
from radarplan.physics.models.geometry import azimuth_deg
from radarplan.physics.models.numeric import evaluate
from radarplan.physics.world import World

CHECK_RATE_HZ = 50.0
CHEB_DEGREE = 40
# States may leave their bounds by this fraction of the bounded range before the check
# fails: collocation holds bounds at the nodes, and the re-simulation strays a little.
BOUND_SLACK = 0.005
# Terrain clearance may dip this fraction below min_agl_m between nodes (the NLP holds it
# at the nodes, over a ground spline that errs high).
AGL_SLACK = 0.1


@dataclass(frozen=True)
class FlightPhase:
    kind: PhaseKind
    leg: int
    t0: float
    tf: float
    breaks: tuple[float, ...] = ()   # control discontinuities inside the phase


@dataclass
class Track:
    """The re-simulated flight, sampled on a uniform clock plus every phase boundary."""

    t: np.ndarray
    x: np.ndarray            # (6, n) states
    u: np.ndarray            # (3, n) controls as flown (clipped)
    pd_network: np.ndarray
    pd: np.ndarray           # (radars, n)
    rcs_dbsm: np.ndarray     # (radars, n)
    azimuth_deg: np.ndarray  # (radars, n)
    fuel_kg: np.ndarray      # cumulative
    distance_m: np.ndarray   # cumulative ground distance
    phase_index: np.ndarray
    end_states: np.ndarray    # (6, phases) flown state at each phase's end
    seams_m: tuple[float, ...] = ()   # flown phase end to the plan's next phase start
    kinds: tuple[PhaseKind, ...] = ()  # of each phase, as phase_index counts them
    unflown: tuple[tuple[float, float], ...] = ()   # control segments the flight could not fly


class FlightStopped(RuntimeError):
    """The controls cannot be flown on: the integrator gave up inside a segment."""

    def __init__(self, a: float, b: float, cause: Exception):
        code = re.search(r'returned "(\w+)"', str(cause))
        super().__init__(f"the flight cannot be flown between t = {a:.1f} s and {b:.1f} s "
                         f"(the integrator gave up: {code[1] if code else cause})")


@dataclass
class Verdict:
    won: bool
    reasons: list[str]
    max_exposure_s: float
    n_exposures: int
    min_stealth_gap_s: float | None
    max_pd_in_stealth: float
    max_position_drift_m: float
    waypoint_miss_m: list[float]
    max_seam_m: float
    control_overshoot: float
    exposures: list[tuple[float, float]] = field(default_factory=list)   # radar tracks
    detections: list[tuple[float, float]] = field(default_factory=list)  # Pd above p_low
    stealth_violations: list[tuple[float, float]] = field(default_factory=list)

    @property
    def label(self) -> str:
        return "won" if self.won else "lost"

    def summary(self) -> dict:
        return {
            "verdict": self.label, "reasons": self.reasons,
            "max_exposure_s": self.max_exposure_s, "n_exposures": self.n_exposures,
            "min_stealth_gap_s": self.min_stealth_gap_s,
            "max_pd_in_stealth": self.max_pd_in_stealth,
            "max_position_drift_m": self.max_position_drift_m,
            "max_seam_m": self.max_seam_m,
            "waypoint_miss_m": self.waypoint_miss_m,
            "control_overshoot": self.control_overshoot,
            "exposures": [[a, b] for a, b in self.exposures],
            "detections": [[a, b] for a, b in self.detections],
        }


def resimulate(scenario: Scenario, world: World, x0: np.ndarray,
               controls: Callable[[np.ndarray], np.ndarray], phases: Sequence[FlightPhase],
               rate_hz: float = CHECK_RATE_HZ,
               restart: Callable[[np.ndarray], np.ndarray] | None = None) -> Track:
    """Integrate the dynamics under ``controls(t)`` -> (3, n) and sample the flight.

    With ``restart`` (the planned states at given times), every phase after the first
    starts from the plan's state; without it the flight runs on from ``x0``.
    """
    lo, hi = _control_limits(scenario)

    def flown(t):
        return np.clip(controls(np.atleast_1d(t)), lo[:, None], hi[:, None])

    t_end = phases[-1].tf
    clock = np.arange(phases[0].t0, t_end, 1.0 / rate_hz)
    marks = [p.t0 for p in phases] + [t_end]
    times = np.unique(np.concatenate([clock, marks]))
    states = np.empty((6, times.size))
    state = np.asarray(x0, dtype=float)
    edges = sorted({*marks, *(b for p in phases for b in p.breaks)})
    phase_starts = {p.t0 for p in phases[1:]}
    seams, flown_end, unflown = [], {}, []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if a in phase_starts:
            flown_end[a] = state.copy()
            if restart is not None:
                planned = np.asarray(restart(np.array([a])), dtype=float)[:, 0]
                seams.append(float(np.hypot(*(state[:2] - planned[:2]))))
                state = planned
        if b - a <= 1e-12:
            continue
        mask = (times >= a) & (times <= b)
        try:
            samples, state = _fly_segment(flown, a, b, state, times[mask])
        except RuntimeError as exc:
            if restart is None:
                raise FlightStopped(a, b, exc) from None
            # Controls that stall the aircraft (its flight-path rate grows as 1/v): the
            # plan is lost; the track holds the plan's own states where it was not flown.
            unflown.append((a, b))
            samples = np.asarray(restart(times[mask]), dtype=float)
            state = np.asarray(restart(np.array([b])), dtype=float)[:, 0]
        states[:, mask] = samples
    ends = np.column_stack([*(flown_end[p.t0] for p in phases[1:]), state])
    return _track(world, times, states, flown(times), phases, ends, tuple(seams),
                  tuple(unflown))


def _fly_segment(flown, a: float, b: float, state: np.ndarray, times: np.ndarray):
    """The states at ``times`` (within [a, b]) and at ``b``, flown from ``state`` at ``a``
    on one control segment, the controls as a Chebyshev series.

    Inside a mesh interval the planned controls are one polynomial, so a series of
    degree CHEB_DEGREE through Chebyshev points reproduces them (exactly up to that
    degree).  CVODES integrates it (tolerances 1e-10 relative, 1e-8 absolute) on the
    segment's own clock, tau in [-1, 1], output at every sample.
    """
    k = np.arange(CHEB_DEGREE + 1)
    nodes = np.cos(np.pi * (k + 0.5) / (CHEB_DEGREE + 1))
    coeffs = np.polynomial.chebyshev.chebfit(nodes, flown(a + (nodes + 1.0) * (b - a) / 2.0).T,
                                             CHEB_DEGREE)
    tau = np.clip(2.0 * (times - a) / (b - a) - 1.0, -1.0, 1.0)
    grid = np.unique(np.append(tau[tau > -1.0 + 1e-12], 1.0))
    segment = ca.integrator("segment", "cvodes", _segment_ode(), -1.0, grid,
                            {"abstol": 1e-8, "reltol": 1e-10, "max_num_steps": 100000,
                             "disable_internal_warnings": True})
    out = np.asarray(segment(x0=state, p=np.append(coeffs.ravel(order="F"),
                                                   0.5 * (b - a)))["xf"])
    flown_at = np.column_stack([state, out])
    where = np.searchsorted(np.append(-1.0, grid), tau)
    return flown_at[:, np.clip(where, 0, grid.size)], out[:, -1]


@functools.cache
def _segment_ode() -> dict:
    """dx/dtau = (b - a)/2 f(x, u(tau)), u a Chebyshev series (parameters: its
    coefficients by control, then (b - a)/2), summed by Clenshaw's recurrence."""
    x, tau = ca.SX.sym("x", 6), ca.SX.sym("tau")
    c = ca.SX.sym("c", 3 * (CHEB_DEGREE + 1))
    half = ca.SX.sym("half")
    table = ca.reshape(c, CHEB_DEGREE + 1, 3)
    b1, b2 = ca.SX.zeros(1, 3), ca.SX.zeros(1, 3)
    for j in range(CHEB_DEGREE, 0, -1):
        b1, b2 = 2 * tau * b1 - b2 + table[j, :], b1
    u = (tau * b1 - b2 + table[0, :]).T
    return {"x": x, "p": ca.vertcat(c, half), "t": tau, "ode": half * dynamics(x, u, G0)}


def _control_limits(scenario: Scenario):
    u = scenario.uav
    return (np.array([u.n_x_min, u.n_y_min, u.n_h_min]),
            np.array([u.n_x_max, u.n_y_max, u.n_h_max]))


def _track(world: World, t, x, u, phases, end_states, seams, unflown=()) -> Track:
    seen = world.detect(x)
    # Eq. (5)'s factor 1 + f1 dv/dt goes below zero when braking hard; no engine burns
    # negative fuel, so the flown record floors the flow at zero (the NLP uses the model).
    fuel_rate = np.maximum(evaluate(world.fuel.function(), x, u)[0], 0.0)
    fuel = np.concatenate([[0.0], np.cumsum(0.5 * (fuel_rate[1:] + fuel_rate[:-1]) * np.diff(t))])
    step = np.hypot(np.diff(x[0]), np.diff(x[1]))
    starts = np.array([p.t0 for p in phases])
    index = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(phases) - 1)
    return Track(t=t, x=x, u=u, pd_network=seen.pd_network, pd=seen.pd, rcs_dbsm=seen.rcs_dbsm,
                 azimuth_deg=azimuth_deg(seen.cos_az, seen.sin_az),
                 fuel_kg=fuel, distance_m=np.concatenate([[0.0], np.cumsum(step)]),
                 phase_index=index, end_states=end_states, seams_m=seams,
                 kinds=tuple(p.kind for p in phases), unflown=unflown)


def above_intervals(t: np.ndarray, values: np.ndarray, level: float,
                    pad_start: bool = True) -> list[tuple[float, float]]:
    """Maximal intervals with ``values`` above ``level``, each ending on the first sample
    below it and, with ``pad_start``, starting on the last sample below it (the crossing
    lies somewhere between, so the verdict errs on the long side)."""
    above = values > level
    edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(int), [0]])))
    out = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        out.append((float(t[max(a - 1, 0) if pad_start else a]), float(t[min(b, t.size - 1)])))
    return out


def merge_close(intervals: list[tuple[float, float]], gap: float) -> list[tuple[float, float]]:
    """Sorted intervals whose gap is under ``gap`` joined into one."""
    merged: list[tuple[float, float]] = []
    for a, b in intervals:
        if merged and a - merged[-1][1] < gap:
            merged[-1] = (merged[-1][0], b)
        else:
            merged.append((a, b))
    return merged


def exposure_intervals(t: np.ndarray, pd: np.ndarray, p_low: float) -> list[tuple[float, float]]:
    """Detections: maximal intervals with network Pd above p_low, erring long."""
    return above_intervals(t, pd, p_low)


def radar_tracks(detections: list[tuple[float, float]], t_loss: float) -> list[tuple[float, float]]:
    """Detections less than t_loss apart are one track: the radar has not lost the
    aircraft between them, so the track is held from the first to the last."""
    return merge_close(detections, t_loss)


def judge(scenario: Scenario, track: Track, phases: Sequence[FlightPhase],
          planned_states: Callable[[np.ndarray], np.ndarray] | None = None,
          planned_controls: Callable[[np.ndarray], np.ndarray] | None = None,
          waypoint_tolerance_m: float = 500.0, reached: bool = True) -> Verdict:
    """The radar-game verdict on a re-simulated flight; with ``reached`` False, on a
    flight not yet at its route's end (its waypoints are not checked)."""
    game = scenario.game
    reasons: list[str] = []
    detections = exposure_intervals(track.t, track.pd_network, game.p_low)
    exposures = radar_tracks(detections, game.t_loss_s)
    lengths = [b - a for a, b in exposures]
    gaps = [b[0] - a[1] for a, b in zip(exposures, exposures[1:], strict=False)]
    max_exposure = max(lengths, default=0.0)
    if max_exposure > game.t_exposure_s:
        worst = exposures[int(np.argmax(lengths))]
        merged = sum(worst[0] <= a and b <= worst[1] for a, b in detections)
        held = f" ({merged} detections under t_loss apart)" if merged > 1 else ""
        reasons.append(f"radar track held {max_exposure:.1f} s from t = {worst[0]:.1f} s"
                       f"{held}, over t_exposure {game.t_exposure_s:g} s")
    stealth = np.array([phases[i].kind == PhaseKind.STEALTH for i in track.phase_index])
    max_pd_stealth = float(track.pd_network[stealth].max()) if stealth.any() else 0.0
    violations = exposure_intervals(track.t, np.where(stealth, track.pd_network, 0.0), game.p_low)
    misses = _waypoint_misses(scenario, track, phases) if reached else []
    for k, miss in enumerate(misses):
        if miss > waypoint_tolerance_m:
            name = scenario.route.points()[k + 1].name
            reasons.append(f"route point {name!r} missed by {miss:.0f} m "
                           f"(tolerance {waypoint_tolerance_m:g} m)")
    max_seam = max(track.seams_m, default=0.0)
    if max_seam > waypoint_tolerance_m:
        k = int(np.argmax(track.seams_m))
        reasons.append(f"phase {k + 1} flown ends {max_seam:.0f} m from where phase {k + 2} "
                       f"is planned to start (tolerance {waypoint_tolerance_m:g} m)")
    reasons += [f"the controls cannot be flown between t = {a:.1f} s and {b:.1f} s (the "
                "re-flight's integrator gave up there)" for a, b in track.unflown]
    reasons += _unflyable_seams(scenario, track, phases, waypoint_tolerance_m)
    reasons += envelope_problems(scenario, track)
    overshoot = 0.0
    if planned_controls is not None:
        lo, hi = _control_limits(scenario)
        raw = planned_controls(track.t)
        overshoot = float(max(np.max(lo[:, None] - raw), np.max(raw - hi[:, None]), 0.0))
    drift = 0.0
    if planned_states is not None:
        xs = planned_states(track.t)
        drift = float(np.max(np.hypot(*(xs[:2] - track.x[:2])), initial=0.0))
    return Verdict(won=not reasons, reasons=reasons, max_exposure_s=max_exposure,
                   n_exposures=len(exposures), min_stealth_gap_s=min(gaps) if gaps else None,
                   max_pd_in_stealth=max_pd_stealth, max_position_drift_m=drift,
                   waypoint_miss_m=misses, max_seam_m=max_seam, control_overshoot=overshoot,
                   exposures=exposures,
                   detections=detections, stealth_violations=violations)


def _unflyable_seams(scenario: Scenario, track: Track, phases, tolerance_m: float) -> list[str]:
    """Seams where the next phase starts on a speed, heading or flight-path angle the
    flown end could not reach, at the aircraft's load-factor limits, in the time the
    position tolerance takes at its speed (the position seam is judged on its own)."""
    u, out = scenario.uav, []
    n_y = max(abs(u.n_y_min), abs(u.n_y_max))
    for k in range(len(phases) - 1):
        end = track.end_states[:, k]
        start = track.x[:, int(np.searchsorted(track.t, phases[k + 1].t0))]
        v = max(min(end[3], start[3]), 1.0)
        cos_gamma = max(math.cos(end[5]), 1e-3)
        within = tolerance_m / v
        jumps = {"speed": (abs(start[3] - end[3]),
                           G0 * (1.0 + max(u.n_x_max, -u.n_x_min)) * within, "m/s", 1.0),
                 "heading": (abs(math.remainder(start[4] - end[4], 2 * math.pi)),
                             G0 * n_y / (v * cos_gamma) * within, "deg", math.degrees(1.0)),
                 "flight-path angle": (abs(start[5] - end[5]),
                                       G0 * (1.0 + max(u.n_h_max, -u.n_h_min)) / v * within,
                                       "deg", math.degrees(1.0))}
        for name, (jump, reach, unit, show) in jumps.items():
            if jump > reach:
                out.append(f"phase {k + 2} starts {jump * show:.1f} {unit} off phase {k + 1}'s "
                           f"flown end in {name}: more than the aircraft turns or "
                           f"accelerates within the waypoint tolerance ({reach * show:.1f} "
                           f"{unit})")
    return out


def _waypoint_misses(scenario: Scenario, track: Track, phases) -> list[float]:
    targets = scenario.route.points_m()[1:]
    misses = []
    for leg, (tx, ty) in enumerate(targets):
        last = max(i for i, p in enumerate(phases) if p.leg == leg)
        misses.append(float(math.hypot(track.end_states[0, last] - tx,
                                       track.end_states[1, last] - ty)))
    return misses


def envelope_problems(scenario: Scenario, track: Track) -> list[str]:
    """Where a flown track leaves the aircraft's speed, altitude, flight-path angle or
    terrain-clearance limits, or its controls the load-factor limits."""
    u = scenario.uav
    out = []
    checks = [("speed", track.x[3], u.speed_min_mps, u.speed_max_mps, "m/s"),
              ("altitude", track.x[2], u.altitude_min_m, u.altitude_max_m, "m"),
              ("flight-path angle", np.degrees(track.x[5]), u.gamma_min_deg, u.gamma_max_deg,
               "deg")]
    for name, values, lo, hi, unit in checks:
        slack = BOUND_SLACK * (hi - lo)
        if values.min() < lo - slack or values.max() > hi + slack:
            out.append(f"{name} leaves its bounds {lo:g}..{hi:g} {unit} "
                       f"(flown {values.min():.4g}..{values.max():.4g})")
    terrain = scenario.world.terrain
    if terrain is not None and terrain.grid is not None:
        agl = track.x[2] - terrain.grid.ground(track.x[0], track.x[1])
        k = int(np.argmin(agl))
        if agl[k] < (1.0 - AGL_SLACK) * u.min_agl_m:
            out.append(f"terrain clearance {agl[k]:.0f} m at t = {track.t[k]:.1f} s, below "
                       f"min_agl_m {u.min_agl_m:g} m")
    lo, hi = _control_limits(scenario)
    slack = BOUND_SLACK * (hi - lo)
    if np.any(track.u < (lo - slack)[:, None]) or np.any(track.u > (hi + slack)[:, None]):
        out.append("load factors leave their limits")
    return out
