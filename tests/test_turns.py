"""The schedule's heading-offset model, on geometry worked out by hand."""

import math

import numpy as np
import pytest

from radarplan.planning.stages import turns
from radarplan.planning.stages.profile import Profile, arc_index
from radarplan.planning.stages.schedule import (
    Candidate,
    Exposure,
    build_schedule,
    find_crossings,
    search_order,
    turned_candidate,
)

# Three quiet arcs of 112 deg between peaks at 60, 180 and 300 deg (8 deg wide each).
ARCS = [(0.0, math.radians(56.0)), (math.radians(120.0), math.radians(56.0)),
        (math.radians(240.0), math.radians(56.0))]
P_LOW, T_EXPOSURE, T_LOSS = 0.2, 15.0, 60.0


def _gap_profile(half_gap_m=100e3, speed=200.0, x0=-400e3, duration=4000.0):
    """Straight, level flight along y = 0 between radars at (0, -gap) and (0, +gap), both
    in peak reach throughout, never seen at the quiet aspect."""
    t = np.arange(0.0, duration, 0.1)
    x = x0 + speed * t
    # aspect = heading - line of sight, heading 0: the starboard radar climbs 0 -> 180 deg.
    starboard = np.arctan2(half_gap_m, -x)
    aspect = np.vstack([starboard, -starboard])
    rate = np.gradient(np.unwrap(aspect, axis=1), t, axis=1)
    return Profile(t=t, pd=np.zeros_like(t), arc=arc_index(aspect, ARCS),
                   peak_pd=np.ones_like(aspect), leg_ends=[float(t[-1])], aspect=aspect,
                   quiet_pd=np.zeros_like(t), sight_rate=rate)


def test_room_is_the_intersection_of_each_radars_offsets():
    # Aspects +50 and -52 deg in the arc centred on 0 (half width 56, margin 0.5): turning
    # keeps the first inside up to +5.5 deg and the second down to -3.5 deg.
    p = Profile(t=np.array([0.0]), pd=np.zeros(1), arc=np.zeros((2, 1), dtype=int),
                peak_pd=np.ones((2, 1)), leg_ends=[0.0],
                aspect=np.radians([[50.0], [-52.0]]))
    lo, hi = turns.room(p, np.zeros((2, 1), dtype=int), ARCS, math.radians(0.5),
                        np.ones((2, 1), dtype=bool), 0)
    assert math.degrees(lo[:, 0].max()) == pytest.approx(-3.5)
    assert math.degrees(hi[:, 0].min()) == pytest.approx(5.5)
    assert (lo[:, 0].argmax(), hi[:, 0].argmin()) == (1, 0)


def test_opposite_crossings_of_a_gap_are_spread_as_far_as_the_sight_lines_need():
    profile = _gap_profile()
    crossings = find_crossings(profile, P_LOW)
    assert [np.sign(c.change_rad) for c in crossings] == [1.0, -1.0]
    cand = turned_candidate(profile, crossings, ARCS, P_LOW, T_EXPOSURE, T_LOSS)
    assert cand is not None and len(cand.exposures) == 2
    first, second = cand.exposures
    assert {cand.crossings[i].radar for e in cand.exposures for i in e.crossings} == {0, 1}
    # Turning moves both aspects alike, so each radar's angle off the nose, a =
    # atan(gap / -x), must climb from 55.5 deg (both still before their peaks, with the
    # margin) to 64.5 deg (both past them) between the first window's start and the
    # second's end: 100 km (1/tan 55.5 - 1/tan 64.5) / 200 m/s = 105.2 s.
    need = 100e3 * (1 / math.tan(math.radians(55.5)) - 1 / math.tan(math.radians(64.5))) / 200
    span = (second.centre_s + second.length_s / 2) - (first.centre_s - first.length_s / 2)
    assert need == pytest.approx(105.2, abs=0.1)
    assert span >= need - 0.2
    gap = (second.centre_s - second.length_s / 2) - (first.centre_s + first.length_s / 2)
    assert gap >= T_LOSS - 1e-6
    schedule, ends = build_schedule(cand, profile, ARCS, P_LOW)
    assert turns.fits(schedule, ends, profile)


def test_windows_too_close_for_the_sight_lines_do_not_fit():
    # Both crossings come together on the straight flight, midway between leaving the
    # old arc (a = 56 deg) and entering the new (64 deg): windows t_loss apart either side
    # of that span 69 s, short of the 105 s.
    profile = _gap_profile()
    crossings = find_crossings(profile, P_LOW)
    centre = crossings[0].time_s
    close = Candidate("close", (Exposure(centre - 32.25, 4.5, 0, (0,)),
                                Exposure(centre + 32.25, 4.5, 0, (1,))), tuple(crossings))
    at = [(400e3 - 100e3 / math.tan(math.radians(a))) / 200 for a in (56.0, 64.0)]
    assert centre == pytest.approx(sum(at) / 2, abs=0.2)
    schedule, ends = build_schedule(close, profile, ARCS, P_LOW)
    assert not turns.fits(schedule, ends, profile)


def test_no_candidate_for_a_guess_seen_at_the_quiet_aspect():
    profile = _gap_profile()
    profile.quiet_pd[100] = 0.5
    assert turned_candidate(profile, find_crossings(profile, P_LOW), ARCS, P_LOW, T_EXPOSURE,
                            T_LOSS) is None


def _spread_profile(duration=1000.0):
    """Three radars seen with the nose held (arc 0 the nose arc, 1 from 64 to 176 deg):
    A starts on the 60 deg peak (58 deg) and climbs 0.02 deg/s; B sits at 66 deg, in peak
    reach only from 500 s; C creeps from 175 deg up the 180 deg peak's flank and stays
    there, so the guess never crosses it."""
    t = np.arange(0.0, duration, 0.1)
    aspect = np.radians(np.vstack([58.0 + 0.02 * t, np.full_like(t, 66.0),
                                   175.0 + 0.0025 * t]))
    peak = np.ones_like(aspect)
    peak[1, t < 500.0] = 0.0
    rate = np.gradient(np.unwrap(aspect, axis=1), t, axis=1)
    return Profile(t=t, pd=np.zeros_like(t),
                   arc=arc_index(aspect, ARCS),
                   peak_pd=peak, leg_ends=[float(t[-1])], aspect=aspect,
                   quiet_pd=np.zeros_like(t), sight_rate=rate)


def test_a_turn_regroups_radars_spread_wider_than_one_arc():
    # Once B is in reach (440 s: a stealth period before 500 s), A and B in arc 1 need
    # an offset of at least 64.5 - 66 = -1.5 deg, and C in arc 1 at most 175.5 - a_C,
    # under -1.5 deg from 800 s on: the three cannot share one arc then, and C has no
    # crossing of its own in the guess.  Least offset held: A crosses its peak before
    # B comes in, and C the 180 deg peak just before 800 s (held in arc 2 from earlier,
    # C would need 8.5 deg and more for the whole time).
    profile = _spread_profile()
    crossings = find_crossings(profile, P_LOW)
    cand = turned_candidate(profile, crossings, ARCS, P_LOW, T_EXPOSURE, T_LOSS)
    assert cand is not None and len(cand.exposures) == 2
    taken = [[(cand.crossings[i].radar, cand.crossings[i].from_arc, cand.crossings[i].to_arc)
              for i in e.crossings] for e in cand.exposures]
    assert taken == [[(0, 0, 1)], [(2, 1, 2)]]
    first, second = (e.centre_s + e.length_s / 2 for e in cand.exposures)
    assert first <= 440.0 and 700.0 <= second <= 800.0
    schedule, ends = build_schedule(cand, profile, ARCS, P_LOW)
    assert turns.fits(schedule, ends, profile)


def test_regrouped_windows_go_first_when_the_guess_own_crossings_cannot_fit():
    # The guess crosses nothing, so the proposal is one stealth phase holding every radar
    # in arc 1 from the start: A (58 deg) needs an offset of at least 6.5 deg there and
    # C (175 deg) at most 0.5 deg.
    profile = _spread_profile()
    order = search_order(profile, find_crossings(profile, P_LOW), ARCS, P_LOW, T_EXPOSURE,
                         T_LOSS, 3)
    assert order[0].regrouped and order[1].label == "proposal"
    assert not turns.fits(*build_schedule(order[1], profile, ARCS, P_LOW), profile)


def _skim_profile(other_deg: float, duration=600.0):
    """A skims 14 deg past arc 0's edge (aspect 40 deg, 70 deg over 300-420 s); B sits at
    ``other_deg`` throughout; both in peak reach, never seen at the quiet aspect."""
    t = np.arange(0.0, duration, 0.1)
    a = np.where((t >= 300.0) & (t < 420.0), 70.0, 40.0)
    aspect = np.radians(np.vstack([a, np.full_like(t, other_deg)]))
    return Profile(t=t, pd=np.zeros_like(t), arc=arc_index(aspect, ARCS),
                   peak_pd=np.ones_like(aspect), leg_ends=[float(t[-1])], aspect=aspect,
                   quiet_pd=np.zeros_like(t), sight_rate=np.zeros_like(aspect))


def _misfit_deg(cand, profile):
    return math.degrees(turns.misfit(*build_schedule(cand, profile, ARCS, P_LOW), profile))


@pytest.mark.parametrize(("other_deg", "held_first"), [(0.0, True), (-50.0, False)])
def test_a_held_skim_goes_second_where_its_arcs_leave_no_heading(other_deg, held_first):
    # Held, A stays in arc 0 through the skim: an offset of at most 55.5 - 70 = -14.5 deg
    # (0.5 deg margin).  B at -50 deg needs at least -55.5 + 50 = -5.5 deg there: 9 deg
    # short, so the path would have to move.  The proposal takes A into arc 1 and back in
    # two exposures 120 s apart, A needing -5.5 deg or more, which B allows.  B at 0 deg
    # allows down to -55.5 deg: the held arcs fit, and the held candidate stays first.
    profile = _skim_profile(other_deg)
    order = search_order(profile, find_crossings(profile, P_LOW), ARCS, P_LOW, T_EXPOSURE,
                         T_LOSS, 3)
    labels = [c.label for c in order]
    held = order[labels.index("proposal, 1 shallow excursion(s) held")]
    proposal = order[labels.index("proposal")]
    assert (labels.index(held.label) < labels.index("proposal")) == held_first
    assert labels[0] == (held.label if held_first else "proposal")
    assert not held.exposures and len(proposal.exposures) == 2
    assert _misfit_deg(proposal, profile) <= 0.0
    if not held_first:
        assert _misfit_deg(held, profile) == pytest.approx(9.0, abs=0.05)
