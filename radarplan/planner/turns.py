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
"""

from __future__ import annotations

import math

import numpy as np

from radarplan.planner.profile import Profile, first_arc
from radarplan.planner.types import Schedule
from radarplan.scenario import PhaseKind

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
        self.steps += 1
        if self.steps > MAX_STEPS or cost >= self.best[0]:
            return
        t = self.p.t
        lo_rows, hi_rows = room(self.p, self._arcs_from(arc, ptr, start), self.arcs,
                                self.margin, self.mask, start)
        lo, hi = lo_rows.max(axis=0), hi_rows.min(axis=0)
        # Offset the path has to hold, sample by sample: the room's distance from zero.
        held = np.maximum(np.maximum(lo, -hi), 0.0) * self.dt
        bad = np.flatnonzero(lo > hi)
        if not bad.size:
            total = cost + float(held.sum())
            if total < self.best[0]:
                self.best = (total, windows, list(ptr))
            return
        if bad[0] == 0:
            return
        s = start + int(bad[0])
        options = []
        # The radars whose arcs ran out there (none where the offset cap binds).
        cap = len(arc)
        for r, sign in ((int(hi_rows[:, bad[0]].argmin()), 1.0),
                        (int(lo_rows[:, bad[0]].argmax()), -1.0)):
            i = self.next_needing(ptr, r, s)[0] if r != cap else None
            if i is not None and math.copysign(1.0, self.crossings[i].change_rad or 0.0) == sign:
                options.append((self.crossings[i].time_s, r, sign))
        earliest = t[0] + 2.0 if last_end is None else last_end + self.t_loss
        for _, r, sign in sorted(options):
            along = [r] + [q for q in range(len(arc))
                           if q != r and self._coming(ptr, q, sign, float(t[s]))]
            for bundle in ([along, [r]] if len(along) > 1 else [[r]]):
                for back in EARLIER_S:
                    end = float(t[s]) - END_BEFORE_S - back
                    length = min(WINDOW_SHARE * self.t_exposure, end - earliest)
                    if length < MIN_WINDOW_SHARE * self.t_exposure or end > t[-1] - 2.0:
                        continue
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

    def _coming(self, ptr, q: int, sign: float, now: float) -> bool:
        """Whether radar q's next crossing goes the same way, soon enough to share."""
        i = self.next_needing(ptr, q, self._index(now))[0]
        if i is None:
            return False
        c = self.crossings[i]
        return math.copysign(1.0, c.change_rad or 0.0) == sign and \
            c.time_s <= now + self.t_loss + self.t_exposure


def turned(profile: Profile, crossings, arcs, p_low: float, relevant_fraction: float,
           margin: float, t_exposure: float, t_loss: float
           ) -> tuple[list[tuple[float, float, tuple[int, ...]]], list[int]] | None:
    """Exposure windows (start, end, crossings taken) that a turn can fly, and the
    crossings that happen (a radar whose next crossing no window took holds its arc from
    there: that crossing and the radar's later ones are left out); or None.

    Only for a guess that stays stealthy at the quiet aspect (its only exposures are the
    peak crossings); the search flies it with the heading offset free and places each
    window just before the offsets run out (see the module's docstring).
    """
    if profile.aspect is None or profile.quiet_pd is None or \
            profile.quiet_pd.max() > p_low or not any(c.needs_exposure for c in crossings):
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
    search.run(arc, [0] * n, 0, None, [])
    cost, windows, ptr = search.best
    if not math.isfinite(cost):
        return None
    # Each radar's crossings up to its first that no window took.
    kept = [i for r, seq in enumerate(search.seq)
            for i in seq[:search.next_needing(ptr, r, profile.t.size)[1]]]
    return windows, sorted(kept)
