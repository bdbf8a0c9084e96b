"""Where a turn can carry the peak crossings: the schedule's heading-offset model.

A turn moves every radar's aspect by the same angle; only the lines of sight, as the
aircraft flies on, move them apart.  So along a guess path, a stealth period can keep
each radar in its quiet arc exactly when, at every moment, some heading offset psi from
the guess puts every radar in reach inside its arc: the offsets that keep radar r in
arc (c, h) are ``[-h - d_r, h - d_r]`` with ``d_r`` the guess aspect's angle from c, and
the period needs their intersection non-empty throughout.  Two radars crossing opposite
ways (either side of a gap) can then only both cross once their sight lines have moved
the two peaks' widths apart, however the windows are placed.

``fits`` checks a laid-out schedule against that; ``turned`` builds exposures from it:
flying the guess with the offset free, a window is placed just before the offsets run
out, and the radar whose arc ran out crosses there (with the others about to cross the
same way), each window at least t_loss after the last, backtracking when none fits.
Where the guess's own crossings cannot be placed so, the radars are regrouped at each
window into the arcs one offset puts them all in (``_Regrouping``).
"""

from __future__ import annotations

import math

import numpy as np

from radarplan.inputs.scenario import PhaseKind
from radarplan.planning.stages.profile import Profile, arc_index, first_arc
from radarplan.planning.stages.types import Crossing, Schedule

# The guess is bent by the offset, which the model ignores: beyond this the model says
# little, and an offset held this far is the radar's cue to cross.
MAX_OFFSET_RAD = math.radians(35.0)
WINDOW_SHARE = 0.4        # of t_exposure: the window a turn needs, with room to spare
MIN_WINDOW_SHARE = 0.2
END_BEFORE_S = 1.0        # a window ends this long before the offsets run out
EARLIER_S = (0.0, 10.0, 25.0)   # window ends tried, before the latest
MAX_STEPS = 400           # room evaluations the search may spend
# What a window costs against offset held (rad s): 5 deg held through one t_exposure.
WINDOW_COST = math.radians(5.0)


def _offsets(aspect: np.ndarray, centre, half) -> tuple[np.ndarray, np.ndarray]:
    """The least and greatest heading offsets keeping each aspect within centre +- half."""
    d = np.angle(np.exp(1j * (aspect - centre)))
    return -half - d, half - d


def room(profile: Profile, arc: np.ndarray, arcs, margin: float, mask: np.ndarray,
         start: int) -> tuple[np.ndarray, np.ndarray]:
    """From sample ``start`` on, per radar (rows) and sample: the least and greatest
    offsets keeping it in its arc (``arc[r, s]``; free where ``mask`` is False or the arc
    is -1), with the offset cap as a last row.  The room is the last row's max to min."""
    centre = np.array([c for c, _ in arcs])[arc[:, start:]]
    half = np.array([h for _, h in arcs])[arc[:, start:]] - margin
    lo, hi = _offsets(profile.aspect[:, start:], centre, half)
    free = ~mask[:, start:] | (arc[:, start:] < 0)
    cap = np.full((1, lo.shape[1]), MAX_OFFSET_RAD)
    return (np.vstack([np.where(free, -np.inf, lo), -cap]),
            np.vstack([np.where(free, np.inf, hi), cap]))


def fits(schedule: Schedule, ends: list[float], profile: Profile) -> bool:
    """Whether every stealth phase's sectors leave a heading offset at every sample."""
    return misfit(schedule, ends, profile) <= 0.0


def misfit(schedule: Schedule, ends: list[float], profile: Profile) -> float:
    """How far (rad) the sectors of the worst stealth phase are from leaving an offset."""
    worst = -math.inf
    if profile.aspect is None:
        return worst
    start = float(profile.t[0])
    for plan, end in zip(schedule.phases, ends, strict=True):
        inside = (profile.t >= start) & (profile.t <= end)
        start = end
        if plan.kind != PhaseKind.STEALTH or not plan.sectors or not inside.any():
            continue
        lo, hi = _offsets(profile.aspect[[s.radar for s in plan.sectors]][:, inside],
                          np.array([[s.centre_rad] for s in plan.sectors]),
                          np.array([[s.half_rad] for s in plan.sectors]))
        worst = max(worst, float((lo.max(axis=0) - hi.min(axis=0)).max()))
    return worst


class _Search:
    """The depth-first search of ``turned``: state is each radar's arc and its next
    crossing in the guess's sequence."""

    def __init__(self, profile: Profile, crossings, arcs, mask, margin, reach: int,
                 t_exposure, t_loss):
        self.p, self.crossings, self.arcs, self.mask, self.margin = (
            profile, crossings, arcs, mask, margin)
        self.reach, self.t_exposure, self.t_loss = reach, t_exposure, t_loss
        n = profile.aspect.shape[0]
        self.seq = [[i for i, c in enumerate(crossings) if c.radar == r] for r in range(n)]
        self.at = [self._index(c.time_s) for c in crossings]   # each crossing's sample
        self.dt = float(np.median(np.diff(profile.t)))
        self.steps = 0
        self.best: tuple[float, list, list] = (math.inf, [], [])

    def _index(self, time_s: float) -> int:
        return int(np.searchsorted(self.p.t, time_s))

    def _advance(self, arc, ptr, upto: int):
        """Arcs and pointers once the crossings needing no exposure, and the stealth
        periods round them, passed before ``upto``."""
        arc, ptr = list(arc), list(ptr)
        for r, seq in enumerate(self.seq):
            while ptr[r] < len(seq) and not self.crossings[seq[ptr[r]]].needs_exposure \
                    and self.at[seq[ptr[r]]] + self.reach <= upto:
                arc[r] = self.crossings[seq[ptr[r]]].to_arc
                ptr[r] += 1
        return arc, ptr

    def _arcs_from(self, arc, ptr, start: int) -> np.ndarray:
        """Each radar's arc per sample (-1: free).  A crossing that needs no exposure
        lifts its radar's sector for the phase it falls in, as the layout does; the
        phase is not known yet, so the radar is free for a stealth period either side."""
        out = np.empty((len(arc), self.p.t.size), dtype=int)
        for r, seq in enumerate(self.seq):
            out[r, :] = arc[r]
            k = ptr[r]
            while k < len(seq) and not self.crossings[seq[k]].needs_exposure:
                at = self.at[seq[k]]
                out[r, at:] = self.crossings[seq[k]].to_arc
                out[r, max(at - self.reach, start):at + self.reach] = -1
                k += 1
        return out

    def next_needing(self, ptr, r: int, upto: int = -1) -> tuple[int | None, int]:
        """Radar r's next crossing that needs an exposure, past those that need none up
        to sample ``upto``; and where it lies in the radar's sequence."""
        seq, k = self.seq[r], ptr[r]
        while k < len(seq) and not self.crossings[seq[k]].needs_exposure and \
                self.at[seq[k]] <= upto:
            k += 1
        ok = k < len(seq) and self.crossings[seq[k]].needs_exposure
        return (seq[k] if ok else None), k

    def run(self, arc, ptr, start: int, last_end: float | None, windows: list,
            cost: float = 0.0) -> None:
        """Branch and bound: every way on from ``start`` within MAX_STEPS; the cheapest
        (least offset held, in rad s, plus WINDOW_COST per window) ends in ``best``."""
        entered = self._enter(arc, ptr, start, windows, cost)
        if entered is None:
            return
        t = self.p.t
        (lo_rows, hi_rows), held, first_bad = entered
        s = start + first_bad
        options = []
        # The radars whose arcs ran out there (none where the offset cap binds).
        cap = len(arc)
        for r, sign in ((int(hi_rows[:, first_bad].argmin()), 1.0),
                        (int(lo_rows[:, first_bad].argmax()), -1.0)):
            i = self.next_needing(ptr, r, s)[0] if r != cap else None
            if i is not None and math.copysign(1.0, self.crossings[i].change_rad or 0.0) == sign:
                options.append((self.crossings[i].time_s, r, sign))
        earliest = t[0] + 2.0 if last_end is None else last_end + self.t_loss
        for _, r, sign in sorted(options):
            along = [r] + [q for q in range(len(arc))
                           if q != r and self._coming(ptr, q, sign, float(t[s]))]
            for bundle in ([along, [r]] if len(along) > 1 else [[r]]):
                for end, length in self._windows(float(t[s]), earliest):
                    e = self._index(end)
                    new_arc, new_ptr = self._advance(arc, ptr, e)
                    taken = []
                    for q in bundle:
                        i, k = self.next_needing(new_ptr, q, e)
                        if i is None:
                            break
                        taken.append(i)
                        new_arc[q] = self.crossings[i].to_arc
                        new_ptr[q] = k + 1
                    else:
                        spent = float(held[:max(self._index(end - length) - start, 0)].sum())
                        self.run(new_arc, new_ptr, e, end,
                                 windows + [(end - length, end, tuple(sorted(taken)))],
                                 cost + spent + WINDOW_COST * self.t_exposure)

    def cheapest_from(self, arc) -> tuple[float, list, list]:
        """(cost, windows, pointers) of the cheapest way from the start with each radar
        in ``arc``; an infinite cost when there is none within MAX_STEPS."""
        self.best, self.steps = (math.inf, [], []), 0
        self.run(list(arc), [0] * len(arc), 0, None, [])
        return self.best

    def _windows(self, before_s: float, earliest: float):
        """(end, length) of the windows tried for a crossing due by ``before_s``."""
        t = self.p.t
        for back in EARLIER_S:
            end = before_s - END_BEFORE_S - back
            length = min(WINDOW_SHARE * self.t_exposure, end - earliest)
            if length >= MIN_WINDOW_SHARE * self.t_exposure and end <= t[-1] - 2.0:
                yield end, length

    def _enter(self, arc, ptr, start: int, windows: list, cost: float):
        """((lo rows, hi rows), offset held, first sample out of room) from ``start`` on;
        None where the branch ends: over MAX_STEPS, no cheaper than the best, in room to
        the end (then kept in ``best`` if cheaper) or out of room at once."""
        self.steps += 1
        if self.steps > MAX_STEPS or cost >= self.best[0]:
            return None
        rows = self.rows_from(arc, ptr, start)
        lo, hi, held = self.room_from(arc, ptr, start, rows)
        bad = np.flatnonzero(lo > hi)
        if not bad.size:
            total = cost + float(held.sum())
            if total < self.best[0]:
                self.best = (total, windows, list(ptr))
            return None
        if bad[0] == 0:
            return None
        return rows, held, int(bad[0])

    def rows_from(self, arc, ptr, start: int):
        return room(self.p, self._arcs_from(arc, ptr, start), self.arcs, self.margin,
                    self.mask, start)

    def room_from(self, arc, ptr, start: int, rows=None):
        """From sample ``start`` on, with each radar held in ``arc``: the least and
        greatest offsets, and the offset the path has to hold (its distance from zero,
        times the sample step)."""
        lo_rows, hi_rows = rows if rows is not None else self.rows_from(arc, ptr, start)
        lo, hi = lo_rows.max(axis=0), hi_rows.min(axis=0)
        return lo, hi, np.maximum(np.maximum(lo, -hi), 0.0) * self.dt

    def _coming(self, ptr, q: int, sign: float, now: float) -> bool:
        """Whether radar q's next crossing goes the same way, soon enough to share."""
        i = self.next_needing(ptr, q, self._index(now))[0]
        if i is None:
            return False
        c = self.crossings[i]
        return math.copysign(1.0, c.change_rad or 0.0) == sign and \
            c.time_s <= now + self.t_loss + self.t_exposure


class _Regrouping(_Search):
    """The search when the guess's own crossings cannot be placed: at each window every
    radar in reach may change arc, to whichever the offset that keeps them all in arcs
    longest puts it in (the few best groupings are tried).  The guess's crossings that
    need no exposure still lift their radars' sectors round them."""

    BRANCH = 2
    OFFSET_STEP_RAD = math.radians(0.25)

    def __init__(self, profile: Profile, crossings, arcs, mask, margin, reach: int,
                 t_exposure, t_loss):
        super().__init__(profile, [c for c in crossings if not c.needs_exposure], arcs,
                         mask, margin, reach, t_exposure, t_loss)
        self.offsets = np.arange(-MAX_OFFSET_RAD, MAX_OFFSET_RAD + 1e-9, self.OFFSET_STEP_RAD)

    def run(self, arc, ptr, start: int, last_end: float | None, windows: list,
            cost: float = 0.0) -> None:
        entered = self._enter(arc, ptr, start, windows, cost)
        if entered is None:
            return
        t = self.p.t
        _, held, first_bad = entered
        earliest = t[0] + 2.0 if last_end is None else last_end + self.t_loss
        for end, length in self._windows(float(t[start + first_bad]), earliest):
            e = self._index(end)
            now_arc, now_ptr = self._advance(arc, ptr, e)
            mid = end - 0.5 * length
            for grouping in self.groupings(now_arc, now_ptr, e):
                taken = tuple(Crossing(r, mid, now_arc[r], grouping[r], True, None,
                                       None if self.p.sight_rate is None
                                       else float(self.p.sight_rate[r, e]))
                              for r in range(len(arc)) if grouping[r] != now_arc[r])
                spent = float(held[:max(self._index(end - length) - start, 0)].sum())
                self.run(grouping, now_ptr, e, end, windows + [(end - length, end, taken)],
                         cost + spent + WINDOW_COST * self.t_exposure)

    def groupings(self, arc, ptr, at: int) -> list[list[int]]:
        """The BRANCH groupings that last longest from sample ``at`` (ties: fewer radars
        moved, then the smaller offset), each the arcs that some offset puts every radar
        in reach in at ``at``; the grouping held now is left out."""
        held = self._arcs_from(arc, ptr, at)[:, at]
        live = np.flatnonzero(self.mask[:, at] & (held >= 0))
        shifted = self.p.aspect[live, at][:, None] + self.offsets[None, :]
        inside = arc_index(shifted, [(c, h - self.margin) for c, h in self.arcs])
        found: dict[tuple, float] = {}
        for j in np.flatnonzero((inside >= 0).all(axis=0)):
            key = tuple(inside[:, j])
            found[key] = min(found.get(key, math.inf), abs(float(self.offsets[j])))
        ranked = []
        for key, psi in found.items():
            grouping = list(arc)
            for r, k in zip(live, key, strict=True):
                grouping[r] = int(k)
            if grouping == list(arc):
                continue
            lo, hi, _ = self.room_from(grouping, ptr, at)
            over = np.flatnonzero(lo > hi)
            lasts = int(over[0]) if over.size else lo.size
            moved = sum(g != a for g, a in zip(grouping, arc, strict=True))
            ranked.append(((-lasts, moved, psi), grouping))
        ranked.sort(key=lambda item: item[0])
        return [grouping for _, grouping in ranked[:self.BRANCH]]


def turned(profile: Profile, crossings, arcs, p_low: float, relevant_fraction: float,
           margin: float, t_exposure: float, t_loss: float
           ) -> tuple[list[tuple[float, float, tuple[int, ...]]], list[Crossing], list[int],
                      bool] | None:
    """Exposure windows (start, end, crossings taken, as indices into the list returned
    with them) that a turn can fly, the crossings that happen, each radar's arc at the
    start and whether they were regrouped; or None.  The crossings are each radar's in
    ``crossings`` up to its first that no window took (it holds its arc from there), and
    any the guess never makes but a window needs (``_Regrouping``): a generated layout's guess
    keeps two radars 3 deg apart on either side of a peak for a minute, and skims
    another's 180 deg peak while the radars in reach spread over more than one arc.

    Only for a guess that stays stealthy at the quiet aspect (its only exposures are the
    peak crossings); the search flies it with the heading offset free and places each
    window just before the offsets run out (see the module's docstring).
    """
    if profile.aspect is None or profile.quiet_pd is None or \
            profile.quiet_pd.max() > p_low:
        return None
    # Sectors hold over whole phases: a radar in reach a stealth period away counts.
    reach = max(1, int(round(t_loss / max(float(np.median(np.diff(profile.t))), 1e-3))))
    kernel = np.ones(2 * reach + 1)
    mask = np.array([np.convolve(row.astype(float), kernel, mode="same") > 0
                     for row in profile.peak_pd > relevant_fraction * p_low])
    search = _Search(profile, crossings, arcs, mask, margin, reach, t_exposure, t_loss)
    n = profile.aspect.shape[0]
    arc = [next((crossings[i].from_arc for i in search.seq[r]), first_arc(profile.arc[r]))
           for r in range(n)]
    regroup = _Regrouping(profile, crossings, arcs, mask, margin, reach, t_exposure, t_loss)
    starts = [arc]
    lo, hi, _ = regroup.room_from(arc, [0] * n, 0)
    if lo[0] > hi[0]:
        # No heading keeps each radar in the arc it is first seen in (one starts on a
        # peak, on its way into the arc beyond, while another sits at that arc's far
        # edge): the start's groupings that some heading allows are tried instead.
        starts = regroup.groupings(arc, [0] * n, 0)
    # The guess's own crossings first; regrouped where they cannot all be placed, or
    # where regrouping holds less offset (a start that lasts by holding 10 deg for good).
    found = None
    for way in (search, regroup):
        for first in starts:
            cost, windows, ptr = way.cheapest_from(first)
            if math.isfinite(cost) and (found is None or cost < found[0]):
                found = (cost, windows, ptr, way, first)
        if found is not None and found[3] is search and found[1]:
            break
    if found is None:
        return None
    _, windows, ptr, way, arc = found
    out, happen = _windows_taken(way, windows, ptr, profile.t.size)
    return out, happen, arc, way is regroup


def _windows_taken(way, windows, ptr, samples: int):
    """The windows with their crossings as indices into the crossings that happen: each
    radar's up to its first that no window took, then those a window adds."""
    kept = sorted(i for r, seq in enumerate(way.seq)
                  for i in seq[:way.next_needing(ptr, r, samples)[1]])
    happen = [way.crossings[i] for i in kept]
    index = {old: new for new, old in enumerate(kept)}
    out = []
    for a, b, taken in windows:
        ids = []
        for c in taken:
            if isinstance(c, Crossing):
                happen.append(c)
                ids.append(len(happen) - 1)
            else:
                ids.append(index[c])
        out.append((a, b, tuple(ids)))
    return out, happen
