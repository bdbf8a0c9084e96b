"""Where the exposures go, which peak crossings each one takes, and the candidates.

A guess trajectory is sampled densely.  For each radar, its aspect moves between quiet
arcs (sectors between RCS peaks); a change of arc while a peak would expose the aircraft
to that radar is a *crossing*, and must happen inside an exposure.  Stretches where the
network Pd exceeds p_low are *events*; events closer than t_loss merge, as no stealth
period could fit between them.

The proposal puts one exposure on each event holding its crossings; an event longer than
t_exposure gets two exposures a stealth period apart, its crossings shared between them.
Candidates around the proposal swap that sharing, drop an exposure or shift windows.
Each stealth phase then keeps, for every radar in peak range, the aspect inside the arc
that the crossings assigned so far leave it in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from radarplan.models.rcs import PeaksRcs, RcsModel
from radarplan.planner.formulation import EXPOSURE, STEALTH, PhasePlan, Schedule, Sector

RELEVANT_FRACTION = 0.5  # a radar matters in a phase once a peak would give it 0.5 p_low


@dataclass(frozen=True)
class Crossing:
    radar: int
    time_s: float
    from_arc: int
    to_arc: int
    needs_exposure: bool


@dataclass(frozen=True)
class Exposure:
    centre_s: float
    length_s: float
    leg: int
    crossings: tuple[int, ...] = ()   # indices into the crossing list


@dataclass(frozen=True)
class Candidate:
    label: str
    exposures: tuple[Exposure, ...]


@dataclass
class Profile:
    """A guess trajectory sampled densely, as the scheduler sees it."""

    t: np.ndarray
    pd: np.ndarray            # network Pd with the full RCS model
    arc: np.ndarray           # (radars, samples) quiet-arc index, -1 inside a peak
    peak_pd: np.ndarray       # (radars, samples) Pd if the radar saw the loudest aspect
    leg_ends: list[float]


def quiet_arcs(rcs: RcsModel, step_deg: float = 0.05) -> list[tuple[float, float]]:
    """Azimuth arcs (centre, half width, radians) clear of every RCS peak.

    For a peaks model a point is quiet where the peaks add less than 1 dB to the base
    curve; for a table, where the RCS is within 3 dB of its median.
    """
    az = np.arange(0.0, 360.0, step_deg)
    level = rcs.dbsm_at(az)
    if isinstance(rcs, PeaksRcs):
        base = PeaksRcs(rcs.base_dbsm, (), base_cos_db=rcs.base_cos_db,
                        base_sin_db=rcs.base_sin_db).dbsm_at(az)
        quiet = level - base < 1.0
    else:
        quiet = level < np.median(level) + 3.0
    if quiet.all():
        return [(0.0, math.pi)]
    first_loud = int(np.flatnonzero(~quiet)[0])
    q = np.roll(quiet, -first_loud)  # starts on a loud sample, so no arc wraps
    arcs = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], q.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        lo = az[(a + first_loud) % az.size]
        width = (b - a - 1) * step_deg
        arcs.append((math.radians(lo + width / 2), math.radians(width / 2)))
    return arcs


def arc_index(aspect_rad: np.ndarray, arcs: list[tuple[float, float]]) -> np.ndarray:
    idx = np.full(aspect_rad.shape, -1)
    for k, (c, h) in enumerate(arcs):
        idx[np.cos(aspect_rad - c) >= math.cos(h)] = k
    return idx


def find_crossings(profile: Profile, p_low: float) -> list[Crossing]:
    out = []
    for r in range(profile.arc.shape[0]):
        seq = profile.arc[r]
        known = np.flatnonzero(seq >= 0)
        if known.size == 0:
            continue
        changes = np.flatnonzero(np.diff(seq[known]) != 0)
        for c in changes:
            a, b = known[c], known[c + 1]
            mid = (a + b) // 2
            out.append(Crossing(r, float(profile.t[mid]), int(seq[a]), int(seq[b]),
                                bool(profile.peak_pd[r, a:b + 1].max() > p_low)))
    return sorted(out, key=lambda c: (c.time_s, c.radar))


def find_events(profile: Profile, p_low: float, t_loss: float) -> list[tuple[float, float]]:
    above = profile.pd > p_low
    events: list[list[float]] = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(int), [0]])))
    t = profile.t
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        start, end = t[a], t[min(b, t.size - 1)]
        if events and start - events[-1][1] < t_loss:
            events[-1][1] = end
        else:
            events.append([start, end])
    return [(float(a), float(b)) for a, b in events]


def _leg_of(time_s: float, leg_ends: list[float]) -> int:
    return min(int(np.searchsorted(leg_ends, time_s)), len(leg_ends) - 1)


def propose(profile: Profile, crossings: list[Crossing], p_low: float, t_exposure: float,
            t_loss: float) -> list[Exposure]:
    exposures = []
    for start, end in find_events(profile, p_low, t_loss):
        inside = tuple(i for i, c in enumerate(crossings)
                       if c.needs_exposure and start - 1.0 <= c.time_s <= end + 1.0)
        centre, length = 0.5 * (start + end), end - start
        guess_len = min(0.8 * t_exposure, max(length, 0.3 * t_exposure))
        if length <= t_exposure or len(inside) < 2:
            exposures.append(Exposure(centre, guess_len, _leg_of(centre, profile.leg_ends), inside))
            continue
        offset = 0.5 * (t_loss + 0.8 * t_exposure)
        first, second = inside[0::2], inside[1::2]
        for c, share in ((centre - offset, first), (centre + offset, second)):
            exposures.append(Exposure(c, 0.6 * t_exposure, _leg_of(c, profile.leg_ends), share))
    # Crossings that need an exposure but fell outside every event still need one.
    taken = {i for e in exposures for i in e.crossings}
    for i, c in enumerate(crossings):
        if c.needs_exposure and i not in taken:
            exposures.append(Exposure(c.time_s, 0.5 * t_exposure,
                                      _leg_of(c.time_s, profile.leg_ends), (i,)))
    return sorted(exposures, key=lambda e: e.centre_s)


def candidates(proposal: list[Exposure], t_exposure: float, budget: int) -> list[Candidate]:
    """The proposal first, then its neighbours: crossings swapped between adjacent
    exposures, one exposure fewer, windows shifted."""
    out = [Candidate("proposal", tuple(proposal))]
    for i in range(len(proposal) - 1):
        a, b = proposal[i], proposal[i + 1]
        if a.crossings and b.crossings:
            swapped = list(proposal)
            swapped[i], swapped[i + 1] = replace(a, crossings=b.crossings), replace(
                b, crossings=a.crossings)
            out.append(Candidate(f"swap crossings of exposures {i + 1} and {i + 2}",
                                 tuple(swapped)))
    for i in range(len(proposal)):
        if not proposal[i].crossings:
            out.append(Candidate(f"drop exposure {i + 1}", tuple(proposal[:i] + proposal[i + 1:])))
    for shift in (-0.3 * t_exposure, 0.3 * t_exposure):
        if proposal:
            out.append(Candidate(f"shift windows {shift:+.1f} s", tuple(
                replace(e, centre_s=e.centre_s + shift) for e in proposal)))
    return out[:max(1, budget)]


def build_schedule(candidate: Candidate, profile: Profile, crossings: list[Crossing],
                   arcs: list[tuple[float, float]], p_low: float,
                   min_stealth_s: float = 2.0) -> tuple[Schedule, list[float]]:
    """Phases and their end times (on the guess's clock), with each stealth phase's sectors."""
    phases, ends = [], []
    leg_start = 0.0
    for leg, leg_end in enumerate(profile.leg_ends):
        cursor = leg_start
        for ex in (e for e in candidate.exposures if e.leg == leg):
            half = ex.length_s / 2
            centre = min(max(ex.centre_s, cursor + min_stealth_s + half),
                         leg_end - min_stealth_s - half)
            if centre - half - cursor < min_stealth_s:
                continue  # no room in this leg: the exposure is dropped
            phases.append(PhasePlan(STEALTH, leg, centre - half - cursor))
            ends.append(centre - half)
            phases.append(PhasePlan(EXPOSURE, leg, ex.length_s, crossings=ex.crossings))
            ends.append(centre + half)
            cursor = centre + half
        phases.append(PhasePlan(STEALTH, leg, leg_end - cursor))
        ends.append(leg_end)
        leg_start = leg_end
    schedule = Schedule(phases)
    _assign_sectors(schedule, ends, profile, crossings, arcs, p_low)
    return schedule, ends


def manual_schedule(leg_kinds: list[list[str]], profile: Profile, crossings: list[Crossing],
                    arcs, p_low: float, t_exposure: float) -> tuple[Schedule, list[float]]:
    """The scenario's own phase sequence; each crossing goes to the nearest exposure."""
    phases, ends, leg_start = [], [], 0.0
    exposure_times = []
    for leg, (kinds, leg_end) in enumerate(zip(leg_kinds, profile.leg_ends, strict=True)):
        n_exp = kinds.count(EXPOSURE)
        exp_len = min(0.6 * t_exposure, 0.5 * (leg_end - leg_start) / max(n_exp, 1))
        stealth_len = (leg_end - leg_start - n_exp * exp_len) / max(len(kinds) - n_exp, 1)
        cursor = leg_start
        for kind in kinds:
            length = exp_len if kind == EXPOSURE else stealth_len
            phases.append(PhasePlan(kind, leg, length))
            if kind == EXPOSURE:
                exposure_times.append((len(phases) - 1, cursor + length / 2))
            cursor += length
            ends.append(cursor)
        ends[-1] = leg_end
        leg_start = leg_end
    for i, c in enumerate(crossings):
        if c.needs_exposure and exposure_times:
            k = min(exposure_times, key=lambda e: abs(e[1] - c.time_s))[0]
            phases[k].crossings += (i,)
    schedule = Schedule(phases)
    _assign_sectors(schedule, ends, profile, crossings, arcs, p_low)
    return schedule, ends


def _assign_sectors(schedule: Schedule, ends: list[float], profile: Profile,
                    crossings: list[Crossing], arcs, p_low: float) -> None:
    n_radars = profile.arc.shape[0]
    current = [_first_arc(profile.arc[r]) for r in range(n_radars)]
    start = float(profile.t[0])
    for plan, end in zip(schedule.phases, ends, strict=True):
        if plan.kind == EXPOSURE:
            for i in plan.crossings:
                current[crossings[i].radar] = crossings[i].to_arc
            start = end
            continue
        inside = (profile.t >= start) & (profile.t <= end)
        sectors = []
        for r in range(n_radars):
            if current[r] < 0 or not inside.any() or \
                    profile.peak_pd[r, inside].max() <= RELEVANT_FRACTION * p_low:
                continue
            free = [c for c in crossings if c.radar == r and not c.needs_exposure
                    and start <= c.time_s <= end]
            if free:
                current[r] = free[-1].to_arc  # changes arc while far away: no sector here
                continue
            centre, half = arcs[current[r]]
            sectors.append(Sector(r, centre, max(half - math.radians(0.5), 0.0)))
        plan.sectors = tuple(sectors)
        start = end


def _first_arc(seq: np.ndarray) -> int:
    known = seq[seq >= 0]
    return int(known[0]) if known.size else -1
