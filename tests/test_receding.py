"""The receding-horizon manoeuvre: one NLP built before take-off, re-solved for any threat."""

import math

import numpy as np
import pytest
import yaml
from conftest import ROOT

from radarplan.inputs.loader import load_scenario
from radarplan.physics.models.radar import Radar
from radarplan.physics.world import build_world
from radarplan.planning.stages.formulation import plan_controls
from radarplan.planning.stages.receding import HorizonPlanner
from radarplan.planning.stages.types import Sampled

SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"
PFA = 1e-6


def _straight_east(x0, seconds=240.0):
    t = np.array([0.0, seconds])
    x = np.column_stack([x0, x0 + np.array([x0[3] * seconds, 0, 0, 0, 0, 0])])
    return Sampled(t, x, plan_controls(np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])),
                   [seconds])


def _round(x0, site, offset_m=8e3):
    """A course past ``site`` on its left, as a grid route round it would go."""
    pts = np.array([[x0[0], x0[1]], [site[0], site[1] + offset_m], [site[0] + 30e3, site[1]]]).T
    seg = np.hypot(*np.diff(pts, axis=1))
    t = np.concatenate([[0.0], np.cumsum(seg)]) / x0[3]
    heading = np.arctan2(*np.diff(pts, axis=1)[::-1])
    x = np.vstack([pts, np.full(3, x0[2]), np.full(3, x0[3]), np.append(heading, heading[-1]),
                   np.zeros(3)])
    return Sampled(t, x, plan_controls(np.vstack([np.zeros(3), np.zeros(3), np.ones(3)])),
                   [t[-1]])


def _threat(x_m, y_m):
    return Radar("T", x_m, y_m, 0.0, ref_range_m=5e3, ref_rcs_m2=0.01, ref_pd=0.2, pfa=PFA)


def _pd(x, site, range_m, rcs_m2):
    """Swerling I through the radar equation, written out here with numpy."""
    snr0 = math.log(PFA) / math.log(0.2) - 1
    r2 = (x[0] - site[0]) ** 2 + (x[1] - site[1]) ** 2 + (x[2] - site[2]) ** 2
    return np.exp(math.log(PFA) / (1 + snr0 * (range_m**2 / r2) ** 2 * rcs_m2 / 0.01))


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    # The small crossing with its radar moved out of reach, on a flat Earth: the threat is
    # the only radar that matters.
    data = yaml.safe_load(SMALL.read_text())
    data["radars"][0]["y_km"] = 200
    data["world"] = {"earth": "flat"}
    path = tmp_path_factory.mktemp("horizon") / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    scenario = load_scenario(path)
    world = build_world(scenario)
    x0 = np.array([-20e3, 0.0, 1000.0, 200.0, 0.0, 0.0])
    return scenario, world, x0


def test_a_moved_threat_is_re_solved_on_the_built_nlp_as_a_fresh_build_solves_it(setup):
    scenario, world, x0 = setup
    shared = HorizonPlanner(scenario, world, slots=1, horizon_s=60.0)
    a, b = (-4e3, 1e3), (-6e3, -1.5e3)
    first = shared.solve(x0, [*world.radars, _threat(*a)], _straight_east(x0),
                         course=_round(x0, a), new=[1])
    moved = shared.solve(x0, [*world.radars, _threat(*b)], _straight_east(x0),
                         course=_round(x0, b), new=[1])
    assert first is not None and moved is not None
    assert not first.reused and moved.reused
    fresh = HorizonPlanner(scenario, world, slots=1, horizon_s=60.0).solve(
        x0, [*world.radars, _threat(*b)], _straight_east(x0), course=_round(x0, b), new=[1])
    assert not fresh.reused
    assert moved.result.objective == pytest.approx(fresh.result.objective, rel=1e-9)
    assert moved.result.objective != pytest.approx(first.result.objective, rel=1e-3)


def test_the_manoeuvre_flown_keeps_out_of_the_threats_coverage(setup):
    # A threat 14 km ahead on the path with a 5 km range at the nose's -20 dBsm: flown
    # straight, the aircraft would be detected within the horizon.
    scenario, world, x0 = setup
    site = (-6e3, 0.0, 0.0)
    straight = _straight_east(x0)
    assert _pd(np.array([[-6e3], [0.0], [1000.0]]), site, 5e3, 0.01)[0] > 0.2
    m = HorizonPlanner(scenario, world, slots=1, horizon_s=60.0).solve(
        x0, [*world.radars, _threat(*site[:2])], straight, course=_round(x0, site), new=[1])
    assert m is not None and m.success
    track, phases = m.flight(scenario, world, 0)
    assert track.t[-1] == pytest.approx(60.0 + m.lead_s)
    azimuth = np.degrees(track.x[4] - np.arctan2(site[1] - track.x[1], site[0] - track.x[0]))
    rcs = 10 ** (world.rcs.dbsm_at(azimuth % 360.0) / 10)
    seen = _pd(track.x, site, 5e3, rcs) > scenario.game.p_low
    # Unseen but while it sweeps the threat across a peak, and then for less than
    # t_exposure; and it ends beyond the threat's base-RCS range (slant: climbing counts).
    stealth = np.zeros(track.t.size, bool)
    for ph in phases:
        if ph.kind == "stealth":
            stealth |= (track.t > ph.t0 + 0.5) & (track.t < ph.tf - 0.5)
    assert not np.any(seen & stealth)
    if seen.any():
        assert m.swept and np.ptp(track.t[seen]) <= scenario.game.t_exposure_s
    assert np.hypot(np.hypot(track.x[0, -1] - site[0], track.x[1, -1]), track.x[2, -1]) > 5e3
