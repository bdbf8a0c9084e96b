"""The radar game's track rule and the re-simulation, on hand-made cases."""

import pytest

from radarplan.planning.verify import radar_tracks


def test_detections_under_t_loss_apart_are_one_track():
    # The radar still holds the track 12 s after losing sight, so 306.6-321.6 is one
    # 15 s track; the next detection, 100 s later, starts a new one.
    tracks = radar_tracks([(306.6, 307.6), (320.1, 321.6), (421.6, 422.0)], t_loss=60.0)
    assert tracks == [(306.6, 321.6), (421.6, 422.0)]


def test_a_gap_of_exactly_t_loss_breaks_the_track():
    assert radar_tracks([(0.0, 1.0), (61.0, 62.0)], t_loss=60.0) == [(0.0, 1.0), (61.0, 62.0)]


def test_resimulation_across_mesh_breaks_closer_than_one_check_step():
    # Level flight with n_h = 1 and no thrust excess or turn keeps speed and heading, so
    # after 3 s at 200 m/s along x the aircraft is 600 m on.  The breaks 4 ms apart leave
    # a segment with no 50 Hz sample in it.
    import numpy as np
    from conftest import SCENARIOS

    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.verify import FlightPhase, resimulate

    scenario = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    phases = [FlightPhase("stealth", 0, 0.0, 3.0, breaks=(1.001, 1.005))]
    level = lambda t: np.vstack([np.zeros_like(t), np.zeros_like(t), np.ones_like(t)])  # noqa: E731
    track = resimulate(scenario, build_world(scenario), np.array([0.0, 0.0, 1000.0, 200.0, 0.0, 0.0]),
                       level, phases)
    assert track.t[-1] == 3.0
    assert track.x[0, -1] == pytest.approx(600.0, abs=1e-6)
    assert np.allclose(track.x[1], 0.0) and np.allclose(track.x[3], 200.0)


def test_each_phase_is_flown_from_the_plans_own_start_and_the_seam_is_measured():
    # The plan says the second phase starts 10 m to the left of where level flight along
    # x gets by t = 1.5 s: the seam is 10 m and the second phase flies on from y = 10 m.
    import numpy as np
    from conftest import SCENARIOS

    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.verify import FlightPhase, resimulate

    scenario = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    phases = [FlightPhase("stealth", 0, 0.0, 1.5), FlightPhase("exposure", 0, 1.5, 3.0)]
    level = lambda t: np.vstack([np.zeros_like(t), np.zeros_like(t), np.ones_like(t)])  # noqa: E731

    def planned(t):
        return np.array([[200.0 * t[0]], [10.0], [1000.0], [200.0], [0.0], [0.0]])

    track = resimulate(scenario, build_world(scenario), np.array([0.0, 0.0, 1000.0, 200.0, 0.0, 0.0]),
                       level, phases, restart=planned)
    assert track.seams_m == pytest.approx((10.0,))
    assert track.x[0, -1] == pytest.approx(600.0, abs=1e-6)
    assert track.x[1, -1] == pytest.approx(10.0, abs=1e-9)
    # The waypoint check uses the flown end of each phase, not the plan's restart.
    assert track.end_states[1, 0] == pytest.approx(0.0, abs=1e-9)
    assert track.end_states[0, 0] == pytest.approx(300.0, abs=1e-6)


@pytest.mark.parametrize("jump_deg, flyable", [(90.0, False), (5.0, True)])
def test_a_seam_that_turns_the_aircraft_faster_than_it_can_is_a_lost_plan(jump_deg, flyable):
    # Level flight at 200 m/s; the second phase is planned to start on another heading.
    # Within the 500 m tolerance (2.5 s at 200 m/s) the lateral load factor turns the
    # aircraft by at most g n_y / v * 2.5 s: 90 deg is out of reach, 5 deg is not.
    import math

    import numpy as np
    from conftest import SCENARIOS

    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.verify import FlightPhase, judge, resimulate

    scenario = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    u = scenario.uav
    reach = math.degrees(9.80665 * max(abs(u.n_y_min), u.n_y_max) / 200.0 * 500.0 / 200.0)
    assert 5.0 < reach < 90.0
    phases = [FlightPhase("stealth", 0, 0.0, 1.5), FlightPhase("stealth", 0, 1.5, 3.0)]
    level = lambda t: np.vstack([np.zeros_like(t), np.zeros_like(t), np.ones_like(t)])  # noqa: E731

    def planned(t):
        return np.array([[300.0], [0.0], [1000.0], [200.0], [math.radians(jump_deg)], [0.0]])

    world = build_world(scenario)
    track = resimulate(scenario, world, np.array([0.0, 0.0, 1000.0, 200.0, 0.0, 0.0]),
                       level, phases, restart=planned)
    verdict = judge(scenario, track, phases, reached=False)
    assert track.seams_m == pytest.approx((0.0,), abs=1e-6)
    turned = [r for r in verdict.reasons if "heading" in r]
    assert (not turned) == flyable, verdict.reasons


def _stalling_flight(restart):
    # Level at 200 m/s, full thrust-off deceleration n_x_min and n_h above 1: the flight
    # path climbs, so dv/dt lies between g (n_x_min - 1) and g n_x_min, and the speed
    # reaches zero between 200 / (g (1 - n_x_min)) and 200 / (g |n_x_min|) s, where the
    # flight-path rate g (n_h - cos gamma) / v has no bound.
    import numpy as np
    from conftest import SCENARIOS

    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.verify import FlightPhase, judge, resimulate

    scenario = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    n_x = scenario.uav.n_x_min
    phases = [FlightPhase("stealth", 0, 0.0, 30.0, breaks=tuple(map(float, range(1, 30))))]

    def controls(t):
        return np.vstack([np.full_like(t, n_x), np.zeros_like(t), np.full_like(t, 1.5)])

    track = resimulate(scenario, build_world(scenario),
                       np.array([0.0, 0.0, 1000.0, 200.0, 0.0, 0.0]), controls, phases,
                       restart=restart)
    stall = (200.0 / (9.80665 * (1.0 - n_x)), 200.0 / (9.80665 * -n_x))
    return track, judge(scenario, track, phases, reached=False), stall


def test_controls_that_stall_the_aircraft_stop_an_open_flight_with_the_segment_named():
    import re

    from radarplan.planning.verify import FlightStopped

    with pytest.raises(FlightStopped) as caught:
        _stalling_flight(None)
    a, b = map(float, re.findall(r"([\d.]+) s\b", str(caught.value)))
    n_x = -2.0   # paper_scenario1's n_x_min, as _stalling_flight flies it
    assert a <= 200.0 / (9.80665 * -n_x) and b >= 200.0 / (9.80665 * (1.0 - n_x))


def test_a_plan_whose_controls_stall_the_aircraft_is_lost_not_a_crash():
    import numpy as np

    def planned(t):
        t = np.atleast_1d(t)
        return np.vstack([200.0 * t, 0 * t, 1000.0 + 0 * t, 200.0 + 0 * t, 0 * t, 0 * t])

    track, verdict, (first, last) = _stalling_flight(planned)
    # Flown on from the plan's state after each stall, it stalls again as often.
    a, b = track.unflown[0]
    assert a <= last and b >= first
    assert not verdict.won
    assert any("cannot be flown" in r for r in verdict.reasons), verdict.reasons
