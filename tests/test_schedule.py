"""The scheduler's proposal on hand-made profiles (times worked out by hand)."""

import numpy as np
import pytest

from radarplan.planner.profile import Profile
from radarplan.planner.schedule import Crossing, propose

T_EXPOSURE, T_LOSS, P_LOW = 15.0, 60.0, 0.2


def profile(t_end: float, loud: list[tuple[float, float]]) -> Profile:
    t = np.arange(0.0, t_end, 0.1)
    pd = np.full_like(t, 0.05)
    for a, b in loud:
        pd[(t >= a) & (t <= b)] = 0.5
    arcs = np.zeros((2, t.size), dtype=int)
    return Profile(t, pd, arcs, np.ones((2, t.size)), [t_end])


def crossing(radar: int, time_s: float) -> Crossing:
    return Crossing(radar, time_s, 0, 1, True)


def test_spread_crossings_in_a_long_event_get_an_exposure_each_at_their_time():
    crossings = [crossing(0, 50.0), crossing(1, 250.0)]
    ex = propose(profile(400.0, [(0.0, 300.0)]), crossings, P_LOW, T_EXPOSURE, T_LOSS)
    assert [e.crossings for e in ex] == [(0,), (1,)]
    assert [e.centre_s for e in ex] == pytest.approx([50.0, 250.0])


def test_crossings_together_in_a_long_event_are_shared_by_two_exposures():
    # Event 100-130 s (longer than 15 s), both crossings at 115 s: two exposures
    # (t_loss + 0.8 t_exposure) / 2 = 36 s either side of the event's centre.
    crossings = [crossing(0, 115.0), crossing(1, 115.0)]
    ex = propose(profile(400.0, [(100.0, 130.0)]), crossings, P_LOW, T_EXPOSURE, T_LOSS)
    assert [e.centre_s for e in ex] == pytest.approx([79.0, 151.0], abs=0.11)
    assert sorted(i for e in ex for i in e.crossings) == [0, 1]


def test_exposures_too_close_for_a_stealth_phase_move_apart():
    # Short events at 100 s and 130 s, 4.5 s exposures: the gap is 30 - 4.5 = 25.5 s,
    # too short for t_loss and too far to merge, so the second moves 34.5 s later.
    crossings = [crossing(0, 100.0), crossing(1, 130.0)]
    ex = propose(profile(400.0, [(99.0, 101.0), (129.0, 131.0)]), crossings, P_LOW,
                 T_EXPOSURE, T_LOSS)
    assert len(ex) == 2
    gap = (ex[1].centre_s - ex[1].length_s / 2) - (ex[0].centre_s + ex[0].length_s / 2)
    assert gap == pytest.approx(T_LOSS)
    assert ex[0].centre_s == pytest.approx(100.0, abs=0.11)


def test_close_exposures_merge_when_they_fit_one():
    crossings = [crossing(0, 100.0), crossing(1, 106.0)]
    ex = propose(profile(400.0, [(99.0, 101.0), (105.0, 107.0)]), crossings, P_LOW,
                 T_EXPOSURE, T_LOSS)
    assert len(ex) == 1 and ex[0].crossings == (0, 1)
    assert ex[0].length_s <= T_EXPOSURE


def test_heavy_tailed_peaks_still_leave_three_quiet_arcs():
    # Lorentzian peaks of 2 deg FWHM, 30-33 dB over the base, fall off as 1/x^2: 60 deg from
    # two peaks they still add about 0.009 m^2 to the 0.01 m^2 base, nearly 3 dB, so no
    # azimuth is within 1 dB of the base; the arcs are where the skirts are lowest.
    from radarplan.models.rcs import Peak, PeaksRcs
    from radarplan.planner.profile import quiet_arcs

    rcs = PeaksRcs(-20.0, (Peak(60, 13.01, 2), Peak(180, 10, 2), Peak(300, 13.01, 2)),
                   shape="lorentzian")
    arcs = quiet_arcs(rcs)
    assert len(arcs) == 3
    for centre, half in arcs:
        for peak in (60, 180, 300):
            assert abs((np.degrees(centre) - peak + 180) % 360 - 180) > np.degrees(half)


# Arcs between peaks at 60, 180 and 300 deg, each 56 deg either side of its centre (the
# 8 deg gaps hold the peaks): arc 0 spans -56..56, arc 1 64..176.
ARCS = [(0.0, np.radians(56.0)), (np.radians(120.0), np.radians(56.0)),
        (np.radians(240.0), np.radians(56.0))]


def aspect_profile(segments: list[tuple[float, float, float]], t_end: float = 600.0) -> Profile:
    """One radar whose aspect is ``deg`` over each (start, end, deg) segment, 40 deg elsewhere."""
    from radarplan.planner.profile import arc_index

    t = np.arange(0.0, t_end, 0.1)
    deg = np.full_like(t, 40.0)
    for a, b, level in segments:
        deg[(t >= a) & (t < b)] = level
    aspect = np.radians(deg)[None, :]
    return Profile(t, np.full_like(t, 0.05), arc_index(aspect, ARCS), np.ones((1, t.size)),
                   [t_end], aspect=aspect, quiet_pd=np.full_like(t, 0.05))


def test_a_skim_over_a_peak_is_held_and_a_real_crossing_kept():
    from radarplan.planner.schedule import find_crossings, hold_shallow_excursions

    # 100-200 s at 100 deg: 44 deg into arc 1, a real visit.  300-350 s at 70 deg: 14 deg
    # past arc 0's edge (56 deg), under the 20 deg a held skim may go.
    prof = aspect_profile([(100.0, 200.0, 100.0), (300.0, 350.0, 70.0)])
    crossings = find_crossings(prof, P_LOW)
    assert [round(c.time_s) for c in crossings] == [100, 200, 300, 350]
    held = hold_shallow_excursions(crossings, prof, ARCS)
    assert [round(c.time_s) for c in held] == [100, 200]


def test_nested_skims_go_shallowest_first():
    from radarplan.planner.schedule import find_crossings, hold_shallow_excursions

    # Two skims 14 and 19 deg deep: the 110-300 s stay in arc 0 between them is 24 deg
    # short of arc 1's edge, but once either skim is held the other one's pair is all
    # that is left, and it is shallow too.
    prof = aspect_profile([(100.0, 110.0, 70.0), (300.0, 320.0, 75.0)])
    crossings = find_crossings(prof, P_LOW)
    assert len(crossings) == 4
    assert hold_shallow_excursions(crossings, prof, ARCS) == []


def test_an_event_made_by_peaks_alone_gets_no_exposure_but_base_coverage_does():
    prof = profile(400.0, [(100.0, 110.0)])
    prof.quiet_pd = np.full_like(prof.t, 0.05)
    assert propose(prof, [], P_LOW, T_EXPOSURE, T_LOSS) == []
    prof.quiet_pd[(prof.t >= 100.0) & (prof.t <= 110.0)] = 0.5
    ex = propose(prof, [], P_LOW, T_EXPOSURE, T_LOSS)
    assert len(ex) == 1 and ex[0].centre_s == pytest.approx(105.0, abs=0.11)
