"""Where the exposures go, which peak crossings each one takes, and the candidates.

A guess trajectory is sampled densely.  For each radar, its aspect moves between quiet
arcs (sectors between RCS peaks); a change of arc while a peak would expose the aircraft
to that radar is a *crossing*, and must happen inside an exposure.  Stretches where the
network Pd exceeds p_low are *events*; events closer than t_loss merge, as no stealth
period could fit between them.

The proposal puts one exposure on each group of crossings, at the guess's own crossing
times, so that the guess already fits the sectors; exposures too close for a stealth
phase between them are grouped and moved apart so that the crossings move least.  A
crossing far from its radar moves its aspect slowly with the nose held (about 0.1 deg/s
at 100 km), so a short exposure carries it across a peak only by turning; crossings that
go opposite ways share an exposure only when their sight lines move fast enough.
Second comes, when it exists, the candidate whose windows a turn can fly (``turns``).
Candidates around the proposal swap crossings between neighbouring exposures, drop an
exposure or shift windows.  A guess that skims
along a peak flips a radar's arc back and forth; excursions shallower than
EXCURSION_DEPTH_DEG are held instead (the radar stays in the arc it left, which bends
the path by about that much), so the first candidate needs fewer exposures; it goes
second where its arcs leave the nose no heading along the guess and the proposal's
miss by less (the path would have to move, not turn).
Each stealth phase then keeps, for every radar in peak range, the aspect inside the arc
that the crossings assigned so far leave it in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from radarplan.inputs.scenario import PhaseKind
from radarplan.physics.models.radar import network_pd
from radarplan.planning.stages import turns
from radarplan.planning.stages.profile import Profile, arc_index, beyond_arc, first_arc
from radarplan.planning.stages.types import Crossing, PhasePlan, Schedule, Sector
from radarplan.planning.verify import above_intervals, merge_close

RELEVANT_FRACTION = 0.5  # a radar matters in a phase once a peak would give it 0.5 p_low
# Holding a radar in its arc through an excursion this deep turns the nose by about as
# much for the excursion's length: far cheaper than two exposures 60 s apart.
EXCURSION_DEPTH_DEG = 20.0
# Every node of a phase depends on its t0 and tf; a phase of 40 minutes gave MUMPS a
# factorisation that ran for minutes and gigabytes.  Long stealth stretches are split.
MAX_STEALTH_PHASE_S = 600.0
# Exposure placement: window end times on this grid; each exposure kept costs this much
# (squared seconds of crossing moved), so that of two equal placements the one with fewer wins.
PLACEMENT_STEP_S = 0.5
GROUP_TIE_S = 1e-3
MIN_STEALTH_S = 2.0   # the shortest stealth phase the layout leaves before or after one
SECTOR_MARGIN_RAD = math.radians(0.5)   # a sector stops this far inside its quiet arc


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
    crossings: tuple[Crossing, ...] = ()   # what the exposures' indices refer to
    # A radar gets sectors in a phase where a peak would give it this share of p_low.
    relevant_fraction: float = RELEVANT_FRACTION
    # Each radar's arc at the start, where not the first its aspect enters on the guess.
    initial_arcs: tuple[int, ...] | None = None
    regrouped: bool = False   # the guess's own crossings could not be flown (turns)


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
            change = rate = None
            if profile.aspect is not None and profile.sight_rate is not None:
                step = float(np.angle(np.exp(1j * (profile.aspect[r, b] - profile.aspect[r, a]))))
                change = step + math.copysign(2 * SECTOR_MARGIN_RAD, step)
                rate = float(profile.sight_rate[r, mid])
            out.append(Crossing(r, float(profile.t[mid]), int(seq[a]), int(seq[b]),
                                bool(profile.peak_pd[r, a:b + 1].max() > p_low), change, rate))
    return sorted(out, key=lambda c: (c.time_s, c.radar))


def find_events(profile: Profile, p_low: float, t_loss: float) -> list[tuple[float, float]]:
    """Stretches with network Pd above p_low, merged when closer than t_loss."""
    return merge_close(above_intervals(profile.t, profile.pd, p_low, pad_start=False), t_loss)


def _leg_of(time_s: float, leg_ends: list[float]) -> int:
    return min(int(np.searchsorted(leg_ends, time_s)), len(leg_ends) - 1)


def propose(profile: Profile, crossings: list[Crossing], p_low: float, t_exposure: float,
            t_loss: float) -> list[Exposure]:
    """One exposure per event that fits one (and whose crossings ``one_window`` can
    carry).  A longer event whose crossings come together gets two exposures sharing them;
    otherwise each crossing gets an exposure at the guess's own crossing time, so the guess
    fits the sectors.
    Exposures closer than t_loss, where no stealth period fits between them, are then
    grouped and moved apart by ``placed``.
    """
    exposures, taken = [], set()
    for start, end in find_events(profile, p_low, t_loss):
        inside = [i for i, c in enumerate(crossings)
                  if c.needs_exposure and start - 1.0 <= c.time_s <= end + 1.0]
        taken.update(inside)
        if not inside and _peaks_only(profile, start, end, p_low):
            continue  # the sectors keep every radar off the peak it touched here
        times = [crossings[i].time_s for i in inside]
        if not inside or end - start <= t_exposure and one_window(
                [crossings[i] for i in inside], min(0.8 * t_exposure, end - start)):
            exposures.append(_exposure(start, end, tuple(inside), t_exposure, profile))
        elif end - start > t_exposure and len(inside) >= 2 and \
                max(times) - min(times) <= 0.8 * t_exposure:
            # Crossings together in an event too long for one exposure: two exposures a
            # stealth period apart share them (both crossings at once is rarely feasible).
            centre, offset = 0.5 * (start + end), 0.5 * (t_loss + 0.8 * t_exposure)
            for c, share in ((centre - offset, inside[0::2]), (centre + offset, inside[1::2])):
                exposures.append(Exposure(c, 0.6 * t_exposure, _leg_of(c, profile.leg_ends),
                                          tuple(share)))
        else:
            exposures += _grouped(crossings, inside, t_exposure, profile)
    exposures += _grouped(crossings, [i for i, c in enumerate(crossings)
                                      if c.needs_exposure and i not in taken], t_exposure, profile)
    return placed(exposures, crossings, t_exposure, t_loss, float(profile.t[0]),
                  float(profile.t[-1]), profile.leg_ends)


def placed(exposures: list[Exposure], crossings: list[Crossing], t_exposure: float,
           t_loss: float, t_start: float, t_end: float, leg_ends: list[float]) -> list[Exposure]:
    """The exposures grouped and placed, t_loss apart, so that the crossings move least.

    Each exposure wants its window where the guess crosses; windows closer than t_loss
    cannot all stay.  Moving a crossing by d seconds bends the path (the radar is held in
    its arc d seconds longer or shorter), so the placement minimises the sum of the
    squared moves: consecutive exposures are grouped into windows of at most 0.8 t_exposure, each
    window at least t_loss after the previous one (and only crossings that one window can
    carry share it: ``one_window``), by dynamic programming over groups and
    window end times on a PLACEMENT_STEP_S grid.  Squared moves share a move out between
    the crossings rather than putting it all on one.  Ties go to fewer exposures.
    """
    items = sorted(exposures, key=lambda e: e.centre_s)
    if len(items) < 2:
        return items
    cap = 0.8 * t_exposure
    lo = np.array([e.centre_s - e.length_s / 2 for e in items])
    hi = np.array([e.centre_s + e.length_s / 2 for e in items])
    first, last = t_start + MIN_STEALTH_S, t_end - MIN_STEALTH_S
    # The grid holds every exposure's own end, so one left where it is moves nothing.
    ends = np.unique(np.concatenate([np.arange(first, last, PLACEMENT_STEP_S), [last],
                                     hi[(hi >= first) & (hi <= last)]]))
    n, m = len(items), ends.size
    cost = np.full((n, m), np.inf)      # items 0..i placed, window i ending at ends[k]
    start_of = np.zeros((n, m), dtype=int)
    best = np.full((n, m), np.inf)      # the least cost of cost[i, :k + 1] ...
    best_at = np.zeros((n, m), dtype=int)   # ... and where it is
    for i in range(n):
        for j in range(i, -1, -1):
            length = min(cap, float(hi[j:i + 1].max() - lo[j:i + 1].min()))
            if j < i and not one_window([crossings[c] for e in items[j:i + 1]
                                         for c in e.crossings], length):
                break
            early = np.maximum(0.0, (ends[:, None] - length) - lo[None, j:i + 1])
            late = np.maximum(0.0, hi[None, j:i + 1] - ends[:, None])
            moved = (early ** 2 + late ** 2).sum(axis=1) + GROUP_TIE_S
            if j == 0:
                total = np.where(ends - length >= first - 1e-9, moved, np.inf)
            else:
                prev = _latest_end(ends, length + t_loss)
                total = moved + np.where(prev >= 0, best[j - 1, np.maximum(prev, 0)], np.inf)
            better = total < cost[i]
            cost[i, better], start_of[i, better] = total[better], j
        best[i] = np.minimum.accumulate(cost[i])
        best_at[i] = _running_argmin(cost[i])
    k = int(np.argmin(cost[-1]))
    if not np.isfinite(cost[-1, k]):
        return items   # no room for them all t_loss apart: the layout drops what does not fit
    return _windows_chosen(items, start_of, best_at, ends, k, (lo, hi, cap), t_loss, leg_ends)


def _windows_chosen(items, start_of, best_at, ends, k, spans, t_loss, leg_ends):
    """The placement's groups read back from its tables, from the last window ending at
    ``ends[k]`` to the first."""
    lo, hi, cap = spans
    out, i = [], len(items) - 1
    while i >= 0:
        j = int(start_of[i, k])
        group = items[j:i + 1]
        length = min(cap, float(hi[j:i + 1].max() - lo[j:i + 1].min()))
        centre = float(ends[k]) - length / 2
        out.append(Exposure(centre, length, _leg_of(centre, leg_ends),
                            tuple(c for e in group for c in e.crossings)))
        if j > 0:
            k = int(best_at[j - 1, _latest_end(ends, length + t_loss)[k]])
        i = j - 1
    return out[::-1]


def one_window(group: list[Crossing], length_s: float) -> bool:
    """Whether one exposure ``length_s`` long can carry every crossing of ``group``.

    In the window each aspect moves by its line-of-sight share (rate x length) plus the
    nose's turn, the same for all.  A turn alone carries crossings that all go one way;
    crossings going opposite ways need a turn psi with rate_i L + psi >= change_i for
    those turning up and rate_j L + psi <= change_j for those turning down.
    """
    known = [c for c in group if c.change_rad is not None and c.sight_rate is not None]
    up = [c.change_rad - c.sight_rate * length_s for c in known if c.change_rad > 0]
    down = [c.change_rad - c.sight_rate * length_s for c in known if c.change_rad < 0]
    return not (up and down) or max(up) <= min(down)


def _latest_end(ends: np.ndarray, before_s: float) -> np.ndarray:
    """For each end time, the index of the last end at least ``before_s`` earlier (or -1)."""
    return np.searchsorted(ends, ends - before_s + 1e-9, side="right") - 1


def _running_argmin(values: np.ndarray) -> np.ndarray:
    """Index of the least of values[:k + 1], for every k."""
    idx = np.arange(values.size)
    is_new = np.concatenate([[True], values[1:] < np.minimum.accumulate(values)[:-1]])
    return np.maximum.accumulate(np.where(is_new, idx, 0))


def _peaks_only(profile: Profile, start: float, end: float, p_low: float) -> bool:
    if profile.quiet_pd is None:
        return False
    inside = (profile.t >= start) & (profile.t <= end)
    return bool(inside.any() and profile.quiet_pd[inside].max() <= p_low)


def _grouped(crossings: list[Crossing], chosen: list[int], t_exposure: float,
             profile: Profile) -> list[Exposure]:
    """An exposure for each crossing, at its time (``placed`` groups them)."""
    return [_exposure(crossings[i].time_s, crossings[i].time_s, (i,), t_exposure, profile)
            for i in chosen]


def _exposure(first: float, last: float, crossings: tuple[int, ...], t_exposure: float,
              profile: Profile) -> Exposure:
    length = min(0.8 * t_exposure, max(last - first, 0.3 * t_exposure))
    centre = 0.5 * (first + last)
    return Exposure(centre, length, _leg_of(centre, profile.leg_ends), crossings)


def candidates(proposal: list[Exposure], crossings: list[Crossing], t_exposure: float,
               budget: int, label: str = "proposal") -> list[Candidate]:
    """The proposal first, then its neighbours: crossings swapped between adjacent
    exposures, one exposure fewer, windows shifted."""
    refs = tuple(crossings)
    out = [Candidate(label, tuple(proposal), refs)]
    for i in range(len(proposal) - 1):
        a, b = proposal[i], proposal[i + 1]
        if a.crossings and b.crossings:
            swapped = list(proposal)
            swapped[i], swapped[i + 1] = replace(a, crossings=b.crossings), replace(
                b, crossings=a.crossings)
            out.append(Candidate(f"swap crossings of exposures {i + 1} and {i + 2}",
                                 tuple(swapped), refs))
    for i in range(len(proposal)):
        if not proposal[i].crossings:
            out.append(Candidate(f"drop exposure {i + 1}", tuple(proposal[:i] + proposal[i + 1:]),
                                 refs))
    for shift in (-0.3 * t_exposure, 0.3 * t_exposure):
        if proposal:
            out.append(Candidate(f"shift windows {shift:+.1f} s", tuple(
                replace(e, centre_s=e.centre_s + shift) for e in proposal), refs))
    return out[:max(1, budget)]


def search_order(profile: Profile, crossings: list[Crossing], arcs, p_low: float,
                 t_exposure: float, t_loss: float, budget: int) -> list[Candidate]:
    """Candidates in the order they are tried: with shallow excursions held (when there
    are any; second where its arcs leave the nose no heading and the proposal's miss by
    less), then the guess's own crossings and that proposal's neighbours, with the
    windows a turn can fly (``turns``) second, or first where only regrouped crossings
    fit."""
    held = hold_shallow_excursions(crossings, profile, arcs)
    order = candidates(propose(profile, crossings, p_low, t_exposure, t_loss), crossings,
                       t_exposure, budget)

    misfits: dict[int, float] = {}   # by id: a candidate's schedule is laid out once

    def misfit(cand: Candidate) -> float:
        if id(cand) not in misfits:
            misfits[id(cand)] = turns.misfit(*build_schedule(cand, profile, arcs, p_low),
                                             profile)
        return misfits[id(cand)]

    if len(held) != len(crossings):
        holding = candidates(propose(profile, held, p_low, t_exposure, t_loss), held,
                             t_exposure, 1, f"proposal, {(len(crossings) - len(held)) // 2} "
                             "shallow excursion(s) held")[0]
        # A held skim should cost a small turn.  Where the held arcs leave the nose no
        # heading along the guess, and miss by more than the proposal's arcs do, the path
        # itself must move, and the proposal goes first: on a generated spiky table and a
        # generated closed fence the held sectors missed by 21.6 and 16.1 deg (the
        # proposal's by 6.3 and 3.2), and their sectors steps stalled after 68 s and 31 s
        # of a 180 s budget; where held
        # candidates won (five fences and loops) they missed by at most 0.5 deg.
        first = misfit(holding) <= max(0.0, misfit(order[0]))
        order.insert(0 if first else 1, holding)
    turn = turned_candidate(profile, held, arcs, p_low, t_exposure, t_loss)
    # Laid out in phases, a radar gets its sector for the whole phase, where the search
    # freed it away from its peak's reach: the candidate goes only when its phases fit.
    # Second: on Scenario 2 and a generated loop a first candidate failing the test still won,
    # nearer the optimum (the path moves, and the sight lines with it).  First when no
    # turn could fly the guess's own crossings and the first candidate's phases fail the
    # test as well (a generated layout's stalled for 120 s of its 180 s).
    if turn is not None and misfit(turn) <= 0.0:
        lead = turn.regrouped and misfit(order[0]) > 0.0
        order.insert(0 if lead else 1, turn)
    return order[:max(1, budget)]


def turned_candidate(profile: Profile, crossings: list[Crossing], arcs, p_low: float,
                     t_exposure: float, t_loss: float) -> Candidate | None:
    """The windows ``turns.turned`` finds, as a candidate; sectors only where a peak
    would reach p_low, as the search assumed."""
    found = turns.turned(profile, crossings, arcs, p_low, 1.0, SECTOR_MARGIN_RAD,
                         t_exposure, t_loss)
    if not found or not found[0]:
        return None
    windows, happen, initial, regrouped = found
    exposures = tuple(Exposure(0.5 * (a + b), b - a, _leg_of(0.5 * (a + b), profile.leg_ends),
                               taken) for a, b, taken in windows)
    return Candidate(f"turns: {len(exposures)} exposure(s) a turn can fly", exposures,
                     tuple(happen), relevant_fraction=1.0, initial_arcs=tuple(initial),
                     regrouped=regrouped)


def hold_shallow_excursions(crossings: list[Crossing], profile: Profile, arcs,
                            max_depth_deg: float = EXCURSION_DEPTH_DEG) -> list[Crossing]:
    """The crossings without each back-and-forth pair whose excursion goes less than
    ``max_depth_deg`` beyond the arc it left, shallowest first (so nested skims go too)."""
    if profile.aspect is None:
        return list(crossings)
    out = []
    for r in sorted({c.radar for c in crossings}):
        seq = [c for c in crossings if c.radar == r]
        while True:
            pairs = [(_depth(profile, r, a, b, arcs[a.from_arc]), k)
                     for k, (a, b) in enumerate(zip(seq, seq[1:], strict=False))
                     if a.to_arc == b.from_arc and b.to_arc == a.from_arc]
            shallow = [p for p in pairs if p[0] <= math.radians(max_depth_deg)]
            if not shallow:
                break
            k = min(shallow)[1]
            del seq[k:k + 2]
        out += seq
    return sorted(out, key=lambda c: (c.time_s, c.radar))


def _depth(profile: Profile, radar: int, a: Crossing, b: Crossing, arc) -> float:
    inside = (profile.t >= a.time_s) & (profile.t <= b.time_s)
    off = beyond_arc(profile.aspect[radar, inside], *arc)
    return float(off.max()) if off.size else 0.0


def build_schedule(candidate: Candidate, profile: Profile, arcs: list[tuple[float, float]],
                   p_low: float,
                   min_stealth_s: float = MIN_STEALTH_S) -> tuple[Schedule, list[float]]:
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
            _stealth(phases, ends, leg, cursor, centre - half)
            phases.append(PhasePlan(PhaseKind.EXPOSURE, leg, ex.length_s, crossings=ex.crossings))
            ends.append(centre + half)
            cursor = centre + half
        _stealth(phases, ends, leg, cursor, leg_end)
        leg_start = leg_end
    schedule = Schedule(phases)
    _assign_sectors(schedule, ends, profile, list(candidate.crossings), arcs,
                    candidate.relevant_fraction * p_low, candidate.initial_arcs)
    return schedule, ends


def _stealth(phases: list[PhasePlan], ends: list[float], leg: int, start: float,
             end: float) -> None:
    """Stealth from ``start`` to ``end`` as phases of at most MAX_STEALTH_PHASE_S."""
    count = max(1, math.ceil((end - start) / MAX_STEALTH_PHASE_S))
    for k in range(1, count + 1):
        phases.append(PhasePlan(PhaseKind.STEALTH, leg, (end - start) / count))
        ends.append(start + (end - start) * k / count)


def manual_schedule(leg_kinds: list[list[str]], profile: Profile, crossings: list[Crossing],
                    arcs, p_low: float, t_exposure: float) -> tuple[Schedule, list[float]]:
    """The scenario's own phase sequence; each crossing goes to the nearest exposure."""
    phases, ends, leg_start = [], [], 0.0
    exposure_times = []
    for leg, (kinds, leg_end) in enumerate(zip(leg_kinds, profile.leg_ends, strict=True)):
        n_exp = kinds.count(PhaseKind.EXPOSURE)
        exp_len = min(0.6 * t_exposure, 0.5 * (leg_end - leg_start) / max(n_exp, 1))
        stealth_len = (leg_end - leg_start - n_exp * exp_len) / max(len(kinds) - n_exp, 1)
        cursor = leg_start
        for kind in kinds:
            length = exp_len if kind == PhaseKind.EXPOSURE else stealth_len
            phases.append(PhasePlan(PhaseKind(kind), leg, length))
            if kind == PhaseKind.EXPOSURE:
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
    _assign_sectors(schedule, ends, profile, crossings, arcs, RELEVANT_FRACTION * p_low)
    return schedule, ends


def _assign_sectors(schedule: Schedule, ends: list[float], profile: Profile,
                    crossings: list[Crossing], arcs, relevant_pd: float,
                    initial: tuple[int, ...] | None = None) -> None:
    n_radars = profile.arc.shape[0]
    current = list(initial) if initial is not None else \
        [first_arc(profile.arc[r]) for r in range(n_radars)]
    taken = {i for plan in schedule.phases if plan.kind == PhaseKind.EXPOSURE
             for i in plan.crossings}
    start = float(profile.t[0])
    for plan, end in zip(schedule.phases, ends, strict=True):
        if plan.kind == PhaseKind.EXPOSURE:
            for i in plan.crossings:
                current[crossings[i].radar] = crossings[i].to_arc
            start = end
            continue
        inside = (profile.t >= start) & (profile.t <= end)
        sectors = []
        for r in range(n_radars):
            # A crossing here that no exposure took (far away, or dropped from this
            # candidate) changes the arc inside the phase: no sector for it here.
            here = [c for i, c in enumerate(crossings) if c.radar == r and i not in taken
                    and start <= c.time_s <= end]
            if here:
                current[r] = here[-1].to_arc
                continue
            if current[r] < 0 or not inside.any() or \
                    profile.peak_pd[r, inside].max() <= relevant_pd:
                continue
            centre, half = arcs[current[r]]
            sectors.append(Sector(r, centre, max(half - SECTOR_MARGIN_RAD, 0.0)))
        plan.sectors = tuple(sectors)
        start = end


def mend_stray_crossings(schedule: Schedule, ends: list[float], flown, arcs, p_low: float,
                         t_loss: float, t_exposure: float
                         ) -> tuple[Schedule, list[float]] | None:
    """``schedule`` (phase end times ``ends``) mended where a radar with no sector in a
    stealth phase was detected with its aspect on a peak (its peak what took the network
    over p_low), on a flown plan ``flown`` =
    (t, phase index, per radar Pd, per radar azimuth in degrees); None when none was.

    Sectors go to the radars a peak reaches along the guess, but the solve moves the path:
    a radar the guess kept out of a peak's reach may be in it on the plan, and with no
    sector its aspect may sit on the peak, or sweep it, between two nodes.  Each such
    radar's detections, in time order, become an exposure (joined to one just made when
    both fit 0.8 t_exposure) where it leaves t_loss of stealth to every other exposure:
    a far radar's slow crossing, which the plan already flies.  A radar whose detections
    get none is held, from STRAY_HOLD_S before them to STRAY_HOLD_S after, in the quiet
    arc it kept most there: a stealth phase of its own within the stealth run, so the
    radar stays free elsewhere.  Returns the mended schedule and its end times.
    """
    t, phase_index, pd, azimuth_deg = flown
    aspect = np.radians(azimuth_deg)
    arc = arc_index(aspect, arcs)
    # A radar is to blame where its aspect is on a peak and the network sees more than
    # p_low while the other radars alone would not: on a generated spiky table's plan a peak gave its
    # radar 0.17 and another radar's quiet aspect 0.045, 0.21 together.
    network = network_pd(pd)
    others = np.array([network_pd(np.delete(pd, r, axis=0)) for r in range(pd.shape[0])])
    on_peak = (arc < 0) & (network > p_low) & ((pd > p_low) | (others <= p_low))
    exposures = [((ends[i - 1] if i else 0.0), e) for i, (plan, e) in
                 enumerate(zip(schedule.phases, ends, strict=True))
                 if plan.kind == PhaseKind.EXPOSURE]
    phases, new_ends, changed = [], [], False
    for i, plan in enumerate(schedule.phases):
        t0, tf = (ends[i - 1] if i else 0.0), ends[i]
        inside = phase_index == i
        held = {sec.radar for sec in plan.sectors}
        stray = [] if plan.kind != PhaseKind.STEALTH else [
            r for r in range(pd.shape[0]) if r not in held and on_peak[r, inside].any()]
        if not stray:
            phases.append(replace(plan))
            new_ends.append(tf)
            continue
        changed = True
        seen = {r: (float(t[inside & on_peak[r]].min()) - 1.0,
                    float(t[inside & on_peak[r]].max()) + 1.0) for r in stray}
        windows = _stray_exposures(sorted(seen.values()), exposures, t0, tf, t_loss,
                                   t_exposure)
        exposures += windows
        holds = {r: (a - STRAY_HOLD_S, b + STRAY_HOLD_S) for r, (a, b) in seen.items()
                 if not any(lo <= a and b <= hi for lo, hi in windows)}
        for lo, hi, kind in _segments(t0, tf, windows, holds.values()):
            part = inside & (t >= lo) & (t <= hi)
            extra = () if kind == PhaseKind.EXPOSURE else tuple(
                _held_arc(r, arc, part, aspect, arcs) for r, (a, b) in holds.items()
                if a < hi and b > lo and part.any())
            phases.append(replace(plan, kind=kind, duration_guess_s=hi - lo,
                                  sectors=() if kind == PhaseKind.EXPOSURE
                                  else plan.sectors + extra))
            new_ends.append(hi)
    return (Schedule(phases), new_ends) if changed else None


STRAY_HOLD_S = 10.0   # a stray radar is held this long either side of its detections


def _stray_exposures(seen, exposures, t0: float, tf: float, t_loss: float,
                     t_exposure: float) -> list[tuple[float, float]]:
    """Exposure windows for detection windows ``seen`` (in time order) in a stealth phase
    [t0, tf]: each, or joined to the last made, where it keeps t_loss from the others."""
    windows: list[tuple[float, float]] = []
    for a, b in seen:
        joined = bool(windows) and max(b, windows[-1][1]) - windows[-1][0] <= 0.8 * t_exposure
        if joined:
            a, b = windows[-1][0], max(b, windows[-1][1])
        others = exposures + (windows[:-1] if joined else windows)
        if (b - a <= 0.8 * t_exposure and a - t0 >= MIN_STEALTH_S and tf - b >= MIN_STEALTH_S
                and all(a - hi >= t_loss or lo - b >= t_loss for lo, hi in others)):
            if joined:
                windows[-1] = (a, b)
            else:
                windows.append((a, b))
    return windows


def _segments(t0: float, tf: float, windows, holds):
    """[t0, tf] cut into (start, end, kind): the exposure ``windows``, and stealth between
    them cut where a hold starts or ends (no stealth piece under MIN_STEALTH_S)."""
    cuts = {t0, tf}
    for lo, hi in holds:
        for c in (lo, hi):
            if t0 + MIN_STEALTH_S <= c <= tf - MIN_STEALTH_S and not any(
                    a - MIN_STEALTH_S < c < b + MIN_STEALTH_S for a, b in windows):
                cuts.add(c)
    for a, b in windows:
        cuts -= {c for c in cuts if a - MIN_STEALTH_S < c < b + MIN_STEALTH_S}
        cuts |= {a, b}
    points = sorted(cuts)
    kept = [points[0]]
    for c in points[1:]:
        if c - kept[-1] >= MIN_STEALTH_S or c == tf or any(c in w for w in windows):
            kept.append(c)
    exposed = {(a, b) for a, b in windows}
    return [(lo, hi, PhaseKind.EXPOSURE if (lo, hi) in exposed else PhaseKind.STEALTH)
            for lo, hi in zip(kept[:-1], kept[1:], strict=True)]


def _held_arc(r: int, arc, part, aspect, arcs) -> Sector:
    """Radar ``r``'s sector in the quiet arc it kept most in ``part`` (the one nearest its
    aspect when it kept none)."""
    known = arc[r, part][arc[r, part] >= 0]
    k = int(np.bincount(known).argmax()) if known.size else int(np.argmin(
        [beyond_arc(aspect[r, part], c, h).min() for c, h in arcs]))
    centre, half = arcs[k]
    return Sector(r, centre, max(half - SECTOR_MARGIN_RAD, 0.0))
