"""The stealthy grid route against the geometry of going around a radar's coverage."""

import json
import math

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.inputs.loader import load_scenario
from radarplan.physics.models.aircraft import N_STATE
from radarplan.physics.world import build_world
from radarplan.planning.stages import starts
from radarplan.planning.stages.corridor import stealth_path

BLOCKED = ROOT / "tests" / "data" / "blocked_leg.yaml"


def test_grid_route_goes_round_the_quiet_coverage():
    s = load_scenario(BLOCKED)
    legs = stealth_path(s, build_world(s))
    poly = legs[0]
    # Quiet-aspect coverage: 20 km slant at 1 km altitude.
    r = math.sqrt(20.0**2 - 1.0**2) * 1e3
    assert np.min(np.hypot(poly[0], poly[1])) > r - 2.5e3  # a grid cell, less smoothing
    # Shortest way round a disc of radius r between points at d on either side:
    # two tangents and the arc between them.
    d = 60e3
    shortest = 2 * math.sqrt(d**2 - r**2) + r * (math.pi - 2 * math.acos(r / d))
    length = float(np.sum(np.hypot(*np.diff(poly, axis=1))))
    assert length == pytest.approx(shortest, rel=0.04)
    assert length >= shortest * 0.99


def test_no_route_when_the_destination_is_covered(tmp_path):
    text = BLOCKED.read_text().replace("end: {name: B, x_km: 60, y_km: 0}",
                                       "end: {name: B, x_km: 5, y_km: 0}")
    path = tmp_path / "s.yaml"
    path.write_text(text)
    s = load_scenario(path)
    assert stealth_path(s, build_world(s)) is None


def test_blocked_leg_is_planned_round_the_radar(tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["solve", str(BLOCKED), "-o", str(out), "--quiet",
                                      "--no-plots"])
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["flight"]["distance_km"] > 126.0  # no shortcut through the coverage
    assert summary["verdict"]["max_exposure_s"] <= 15.0


def test_the_stealth_route_solve_takes_a_path_through_coverage_round_it():
    # Minimum time without rules flies straight through R1 (at the origin; 20 km at the
    # quiet aspect, Pd 0.2 there); the stealth-route solve's path keeps out of that slant
    # range.
    from radarplan.planning.stages.session import PlannerSession
    s = load_scenario(BLOCKED)
    session = PlannerSession(s, build_world(s), s.objective.resolved())
    _, no_rules = starts.no_rules_solve(session)
    straight = session.sampled(no_rules)
    assert np.min(np.hypot(straight.x[0], straight.x[1])) < 5e3
    path = starts.stealth_route_solve(session, straight)
    assert path is not None
    assert np.min(np.sqrt(path.x[0] ** 2 + path.x[1] ** 2 + path.x[2] ** 2)) >= 20e3 * 0.98


BEAM_END = ROOT / "tests" / "data" / "beam_end.yaml"


def _flown(poly: np.ndarray) -> np.ndarray:
    """States at the midpoints of a polyline's segments, flown level along each."""
    x = np.zeros((N_STATE, poly.shape[1] - 1))
    x[:3] = 0.5 * (poly[:, 1:] + poly[:, :-1])
    x[3] = 200.0
    x[4] = np.arctan2(np.diff(poly[1]), np.diff(poly[0]))
    return x


def test_grid_pd_at_many_headings_matches_the_detection_model():
    s = load_scenario(BEAM_END)
    world = build_world(s)
    rng = np.random.default_rng(3)
    x = np.zeros((N_STATE, 400))
    x[0], x[1] = rng.uniform(-20e3, 100e3, 400), rng.uniform(-20e3, 80e3, 400)
    x[2] = 1000.0
    headings = np.radians([0.0, 37.0, 90.0, 200.0, 315.0])
    fast = world.network_pd_headings(x, headings, world.rcs)
    for k, heading in enumerate(headings):
        x[4] = heading
        assert np.max(np.abs(fast[k] - world.detect(x).pd_network)) < 2e-3


def test_grid_route_reaches_an_end_inside_beam_coverage_nose_or_tail_on():
    # B lies 40 km from R1: inside its range abeam (-10 dBsm, 53.3 km), outside it within
    # 40 deg of the nose or tail (-25 dBsm, 25.2 km); the table's beam starts at 60 deg.
    s = load_scenario(BEAM_END)
    world = build_world(s)
    east_into_b = np.zeros((N_STATE, 1))
    east_into_b[:3, 0] = (60e3, 0.0, 1000.0)
    assert world.detect(east_into_b).pd_network[0] > s.game.p_low   # abeam: seen
    legs = stealth_path(s, world)
    assert legs is not None
    flown = _flown(legs[0])
    assert world.detect(flown).pd_network.max() <= s.game.p_low + 0.02   # smoothing
    last_heading = flown[4, -1]
    off_axis = math.degrees(math.acos(abs(math.cos(last_heading - math.pi / 2))))
    assert off_axis < 60.0
