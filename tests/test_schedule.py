"""The scheduler's proposal on hand-made profiles (times worked out by hand)."""

import numpy as np
import pytest

from radarplan.planning.stages.profile import Profile
from radarplan.planning.stages.schedule import Crossing, propose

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


def test_exposures_too_close_for_a_stealth_phase_merge_when_that_moves_crossings_least():
    # Short events at 100 s and 130 s, 4.5 s exposures (97.75-102.25, 127.75-132.25).
    # Apart, the gap of 25.5 s must grow to t_loss: 34.5 s of moves, 17.25 s each, cost
    # 2 x 17.25^2 = 595.  Merged in one 12 s window (0.8 t_exposure), the span of 34.5 s
    # must shrink by 22.5 s, 11.25 s each: 2 x 11.25^2 = 253, the cheaper, centred at 115 s.
    crossings = [crossing(0, 100.0), crossing(1, 130.0)]
    ex = propose(profile(400.0, [(99.0, 101.0), (129.0, 131.0)]), crossings, P_LOW,
                 T_EXPOSURE, T_LOSS)
    assert len(ex) == 1 and ex[0].crossings == (0, 1)
    assert ex[0].centre_s == pytest.approx(115.0)
    assert ex[0].length_s == pytest.approx(0.8 * T_EXPOSURE)


def test_exposures_too_close_for_a_stealth_phase_move_apart_when_that_moves_least():
    # Events at 100 s and 150 s: merged, a span of 54.5 s shrinks to 12 s (2 x 21.25^2 =
    # 903); apart, the gap of 45.5 s grows to 60 s (2 x 7.25^2 = 105): the first moves
    # 7.25 s earlier, the second 7.25 s later, exactly t_loss between them.
    crossings = [crossing(0, 100.0), crossing(1, 150.0)]
    ex = propose(profile(400.0, [(99.0, 101.0), (149.0, 151.0)]), crossings, P_LOW,
                 T_EXPOSURE, T_LOSS)
    assert [e.crossings for e in ex] == [(0,), (1,)]
    assert [e.centre_s for e in ex] == pytest.approx([92.75, 157.25])
    gap = (ex[1].centre_s - ex[1].length_s / 2) - (ex[0].centre_s + ex[0].length_s / 2)
    assert gap == pytest.approx(T_LOSS)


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
    from radarplan.physics.models.rcs import Peak, PeaksRcs
    from radarplan.planning.stages.profile import quiet_arcs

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
    from radarplan.planning.stages.profile import arc_index

    t = np.arange(0.0, t_end, 0.1)
    deg = np.full_like(t, 40.0)
    for a, b, level in segments:
        deg[(t >= a) & (t < b)] = level
    aspect = np.radians(deg)[None, :]
    return Profile(t, np.full_like(t, 0.05), arc_index(aspect, ARCS), np.ones((1, t.size)),
                   [t_end], aspect=aspect, quiet_pd=np.full_like(t, 0.05))


def test_a_skim_over_a_peak_is_held_and_a_real_crossing_kept():
    from radarplan.planning.stages.schedule import find_crossings, hold_shallow_excursions

    # 100-200 s at 100 deg: 44 deg into arc 1, a real visit.  300-350 s at 70 deg: 14 deg
    # past arc 0's edge (56 deg), under the 20 deg a held skim may go.
    prof = aspect_profile([(100.0, 200.0, 100.0), (300.0, 350.0, 70.0)])
    crossings = find_crossings(prof, P_LOW)
    assert [round(c.time_s) for c in crossings] == [100, 200, 300, 350]
    held = hold_shallow_excursions(crossings, prof, ARCS)
    assert [round(c.time_s) for c in held] == [100, 200]


def test_nested_skims_go_shallowest_first():
    from radarplan.planning.stages.schedule import find_crossings, hold_shallow_excursions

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


def turning(radar: int, time_s: float, change_deg: float, rate_deg_s: float) -> Crossing:
    return Crossing(radar, time_s, 0, 1, True, np.radians(change_deg), np.radians(rate_deg_s))


def test_one_turn_carries_crossings_that_go_the_same_way():
    from radarplan.planning.stages.schedule import one_window

    assert one_window([turning(0, 0, 8.0, 0.1), turning(1, 0, 8.0, -0.1)], 12.0)


def test_crossings_going_opposite_ways_share_a_window_only_when_the_sight_lines_carry_them():
    from radarplan.planning.stages.schedule import one_window

    # 12 s at 0.1 deg/s moves each aspect 1.2 deg: +8 needs a turn of at least +6.8 deg,
    # -8 one of at most -6.8 deg, so no one turn does both.  At 1 deg/s the sight lines
    # move 12 deg, more than the 8 each needs: any turn from -4 to +4 deg does both.
    assert not one_window([turning(0, 0, 8.0, 0.1), turning(1, 0, -8.0, -0.1)], 12.0)
    assert one_window([turning(0, 0, 8.0, 1.0), turning(1, 0, -8.0, -1.0)], 12.0)


def test_crossings_one_window_cannot_carry_get_their_own_exposures():
    # At 100 s and 106 s, 4.5 s windows 1.5 s apart, opposite ways at 0.1 deg/s: they
    # cannot share, so the gap grows to t_loss, 58.5 s of moves, 29.25 s each.
    crossings = [turning(0, 100.0, 8.0, 0.1), turning(1, 106.0, -8.0, -0.1)]
    ex = propose(profile(400.0, [(99.0, 101.0), (105.0, 107.0)]), crossings, P_LOW,
                 T_EXPOSURE, T_LOSS)
    assert [e.crossings for e in ex] == [(0,), (1,)]
    assert [e.centre_s for e in ex] == pytest.approx([70.75, 135.25])


def test_the_sight_rate_is_speed_over_range_abeam(tmp_path):
    # Flying east at 200 m/s past a radar 50 km to the left: abeam, its line of sight
    # turns anticlockwise at v / d = 0.004 rad/s, so its aspect (heading less the line of
    # sight) falls at that rate with the nose held; a steady left turn does not change it.
    import yaml
    from conftest import SCENARIOS

    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.stages.profile import profile_of

    data = yaml.safe_load((SCENARIOS / "paper_scenario1.yaml").read_text())
    data["radars"] = [{**data["radars"][0], "x_km": 0.0, "y_km": 50.0}]
    path = tmp_path / "abeam.yaml"
    path.write_text(yaml.safe_dump(data))
    world = build_world(load_scenario(path))
    t = np.linspace(-50.0, 50.0, 1001)
    for turn_rate in (0.0, 0.01):
        x = np.vstack([200.0 * t, 0 * t, 1000.0 + 0 * t, 200.0 + 0 * t, turn_rate * t, 0 * t])
        prof = profile_of(world, t, x, [float(t[-1])], ARCS)
        assert prof.sight_rate[0, 500] == pytest.approx(-200.0 / 50e3, rel=1e-3)


def _stray(detected_s: float):
    """S 0-100, E 100-110, S 110-300, E 300-310, S 310-400, sampled each second; radar 0
    at 50 deg until ``detected_s``, on the 60 deg peak (Pd 0.5) for 2 s, then at 65 deg;
    radar 1 held in a sector in the middle phase and swept there too; radar 2 changes arc
    in the first phase, never detected."""
    from radarplan.inputs.scenario import PhaseKind
    from radarplan.planning.stages.types import PhasePlan, Schedule, Sector
    held = Sector(1, np.radians(240.0), np.radians(57.5))
    kinds = [PhaseKind.STEALTH, PhaseKind.EXPOSURE] * 2 + [PhaseKind.STEALTH]
    schedule = Schedule([PhasePlan(k, 0, sectors=(held,) if i == 2 else ())
                         for i, k in enumerate(kinds)])
    ends = [100.0, 110.0, 300.0, 310.0, 400.0]
    t = np.arange(0.0, 401.0)
    phase = np.searchsorted(ends, t)
    on = (t >= detected_s) & (t <= detected_s + 2)
    az0 = np.where(t < detected_s, 50.0, np.where(on, 60.0, 65.0))
    az1 = np.where(on, 300.0, 250.0)
    az2 = np.where(t < 50, 100.0, 30.0)
    pd = np.vstack([np.where(on, 0.5, 0.01), np.where(on, 0.9, 0.0), np.zeros_like(t)])
    return schedule, ends, (t, phase, pd, np.vstack([az0, az1, az2])), held


# Peaks at 60, 180 and 300 deg: quiet arcs about 0, 120 and 240 deg, 58 deg either side.
STRAY_ARCS = [(0.0, np.radians(58.0)), (np.radians(120.0), np.radians(58.0)),
              (np.radians(240.0), np.radians(58.0))]


def test_a_stray_peak_crossing_with_t_loss_either_side_becomes_an_exposure():
    from radarplan.planning.stages.schedule import mend_stray_crossings
    schedule, ends, flown, held = _stray(200.0)
    out, new_ends = mend_stray_crossings(schedule, ends, flown, STRAY_ARCS, P_LOW,
                                         T_LOSS, T_EXPOSURE)
    # Detected 200-202 s: a 4 s exposure 199-203 s, 89 s after the exposure before it and
    # 97 s before the next (both over t_loss 60 s).
    assert [p.kind.value for p in out.phases] == ["stealth", "exposure"] * 3 + ["stealth"]
    assert new_ends == pytest.approx([100.0, 110.0, 199.0, 203.0, 300.0, 310.0, 400.0])
    before, exposure, after = out.phases[2:5]
    assert exposure.sectors == () and before.sectors == after.sectors == (held,)
    assert schedule.phases[2].sectors == (held,)   # the schedule given is left as it was


def test_a_stray_peak_crossing_too_near_an_exposure_is_held_in_its_arc_around_it():
    from radarplan.planning.stages.schedule import mend_stray_crossings
    schedule, ends, (t, phase, pd, az), held = _stray(150.0)
    az[0, t >= 158] = 50.0   # back from 65 deg after 5 s
    out, new_ends = mend_stray_crossings(schedule, ends, (t, phase, pd, az), STRAY_ARCS,
                                         P_LOW, T_LOSS, T_EXPOSURE)
    # 149 s is 39 s after the exposure before: no exposure fits.  The phase is cut 10 s
    # either side of the detections' 149-153 s; in 139-163 s radar 0 spends 17 s at 50
    # deg and 5 s at 65 deg: held in the arc round 0 deg there, free before and after.
    assert new_ends == pytest.approx([100.0, 110.0, 139.0, 163.0, 300.0, 310.0, 400.0])
    assert [p.kind.value for p in out.phases[2:5]] == ["stealth"] * 3
    assert out.phases[2].sectors == out.phases[4].sectors == (held,)
    [kept, added] = out.phases[3].sectors
    assert kept == held and added.radar == 0
    assert added.centre_rad == pytest.approx(0.0)
    assert added.half_rad == pytest.approx(np.radians(57.5))


def test_detections_in_a_quiet_arc_are_no_stray_crossing():
    from radarplan.planning.stages.schedule import mend_stray_crossings
    schedule, ends, (t, phase, pd, az), _ = _stray(200.0)
    # Radar 0 detected at 50 deg (the base curve, not a peak): the mesh's business.
    quiet = np.where((t >= 120) & (t <= 122), 0.5, 0.0)
    flown = (t, phase, np.vstack([quiet, np.zeros_like(t), np.zeros_like(t)]), az)
    assert mend_stray_crossings(schedule, ends, flown, STRAY_ARCS, P_LOW, T_LOSS,
                                T_EXPOSURE) is None


def _two_strays(first_s: float, second_s: float):
    """As ``_stray``, with radar 1 unsectored and on the 300 deg peak (from 250 to 320
    deg) for 2 s from ``second_s``."""
    schedule, ends, (t, phase, pd, az), _ = _stray(first_s)
    for plan in schedule.phases:
        plan.sectors = ()
    on = (t >= second_s) & (t <= second_s + 2)
    az[1] = np.where(t < second_s, 250.0, np.where(on, 300.0, 320.0))
    pd[1] = np.where(on, 0.5, 0.0)
    return schedule, ends, (t, phase, pd, az)


def test_stray_crossings_close_together_share_one_exposure():
    from radarplan.planning.stages.schedule import mend_stray_crossings
    schedule, ends, flown = _two_strays(200.0, 205.0)
    _, new_ends = mend_stray_crossings(schedule, ends, flown, STRAY_ARCS, P_LOW, T_LOSS,
                                       T_EXPOSURE)
    # 199-203 s and 204-208 s join into one 9 s exposure (at most 0.8 x 15 = 12 s).
    assert new_ends == pytest.approx([100.0, 110.0, 199.0, 208.0, 300.0, 310.0, 400.0])


def test_of_two_stray_crossings_under_t_loss_apart_only_one_gets_an_exposure():
    from radarplan.planning.stages.schedule import mend_stray_crossings
    schedule, ends, (t, phase, pd, az) = _two_strays(170.0, 200.0)
    az[0, t >= 178] = 50.0   # back from 65 deg after 5 s
    out, new_ends = mend_stray_crossings(schedule, ends, (t, phase, pd, az), STRAY_ARCS,
                                         P_LOW, T_LOSS, T_EXPOSURE)
    # 169-173 s is 59 s after the exposure ending at 110 s: under t_loss, so radar 0 is
    # held over 159-183 s instead; 199-203 s is 89 s after it and 97 s before the next:
    # radar 1's exposure.
    assert new_ends == pytest.approx([100.0, 110.0, 159.0, 183.0, 199.0, 203.0, 300.0,
                                      310.0, 400.0])
    assert [p.kind.value for p in out.phases[2:6]] == ["stealth"] * 3 + ["exposure"]
    # 159-183 s: radar 0 at 50 deg for 17 s and at 65 deg for 5 s.
    [hold] = out.phases[3].sectors
    assert hold.radar == 0 and hold.centre_rad == pytest.approx(0.0)
    assert out.phases[2].sectors == out.phases[4].sectors == out.phases[6].sectors == ()


@pytest.mark.parametrize(("quiet_pd", "mended"), [(0.08, True), (0.02, False)])
def test_a_peak_under_p_low_alone_is_stray_where_the_network_goes_over(quiet_pd, mended):
    from radarplan.planning.stages.schedule import mend_stray_crossings
    schedule, ends, (t, phase, pd, az), _ = _stray(200.0)
    on = (t >= 200.0) & (t <= 202.0)
    # Radar 0 on its 60 deg peak at Pd 0.15, radar 2 at a quiet aspect throughout:
    # 1 - 0.85 x 0.92 = 0.218 over p_low 0.2, 1 - 0.85 x 0.98 = 0.167 under it.
    pd = np.vstack([np.where(on, 0.15, 0.01), np.zeros_like(t), np.full_like(t, quiet_pd)])
    out = mend_stray_crossings(schedule, ends, (t, phase, pd, az), STRAY_ARCS, P_LOW,
                               T_LOSS, T_EXPOSURE)
    if not mended:
        assert out is None
        return
    assert out[1] == pytest.approx([100.0, 110.0, 199.0, 203.0, 300.0, 310.0, 400.0])
