"""The corridor search against closed-form routes and hand-timed track rules."""

import json
import math

import numpy as np
import pytest
from conftest import SCENARIOS, read_columns, solved
from test_reproduction import exposures, network_pd

from radarplan.inputs.loader import load_scenario
from radarplan.inputs.paper import PAPER_K1, PAPER_K2, PAPER_K3
from radarplan.physics.world import build_world
from radarplan.planning.stages.corridor import Grid, grid_of
from radarplan.planning.stages.pipeline import PLANNED_OVER_ESTIMATE_MIN
from radarplan.planning.stages.route_search import Rules, corridors, objective_rate

V_MAX, CRUISE = 232.0, 200.0
GRID_ERROR = 0.03   # 16-direction grid paths run at most a few per cent long


def _grid(discs=(), bands=(), cell_m=500.0, half_x=40e3, half_y=30e3):
    """A flat one-layer grid covered by the union of discs (x, y, radius) and of bands
    x0 <= x <= x1 across the whole grid."""
    xs = np.arange(-half_x, half_x + cell_m, cell_m)
    ys = np.arange(-half_y, half_y + cell_m, cell_m)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    inside = np.zeros(gx.shape, bool)
    for cx, cy, r in discs:
        inside |= np.hypot(gx - cx, gy - cy) <= r
    for x0, x1 in bands:
        inside |= (gx >= x0) & (gx <= x1)
    return Grid(xs, ys, np.full((1, *gx.shape), 1000.0), np.where(inside, 1.0, 0.0)[None],
                cell_m, 1.0)


def _run(grid, rules, count=1, start=(-30e3, 0.0), end=(30e3, 0.0)):
    return corridors(grid, [start, end], grid.nearest(start), 0.2, 1.0, rules, count=count)


def _around(d, r):
    """Tangent, arc, tangent round a disc of radius r centred between two points 2d apart."""
    return 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))


def test_a_disc_too_wide_to_cross_in_one_exposure_is_gone_round_both_ways():
    # Chord 20 km: 86 s at top speed, over t_exposure 15 s.
    routes = _run(_grid([(0.0, 0.0, 10e3)]), Rules(15.0, 60.0, V_MAX, CRUISE, 15.0), count=2)
    assert len(routes) == 2
    for route in routes:
        assert route.exposures == 0
        assert route.length_m == pytest.approx(_around(30e3, 10e3), rel=GRID_ERROR)
    sides = sorted(np.sign(np.mean(route.legs[0][1])) for route in routes)
    assert sides == [-1.0, 1.0]      # one round each side


def test_a_disc_whose_chord_fits_in_t_exposure_is_crossed_straight():
    # t_exposure 100 s > 20 km / 232 m/s = 86.2 s: crossing (60 km) beats going round
    # (63.4 km) even with a track costing 15 s.
    route, = _run(_grid([(0.0, 0.0, 10e3)]), Rules(100.0, 60.0, V_MAX, CRUISE, 15.0))
    assert route.length_m == pytest.approx(60e3, rel=GRID_ERROR)
    (first, last), = route.tracks
    assert last - first == pytest.approx(20e3 / V_MAX, abs=2 * 500.0 / V_MAX)
    assert last - first <= 100.0


@pytest.mark.parametrize("gap_m", [15e3, 5e3])
def test_a_second_band_is_crossed_only_after_the_first_track_has_dropped(gap_m):
    # Two 2 km bands across the whole grid, gap_m apart: no way round. At top speed a band
    # takes 8.6 s. A gap of 15 km takes 64.7 s >= t_loss 60 s: straight on, two tracks. A
    # gap of 5 km takes 21.6 s < t_loss: crossed straight it would be one track from the
    # first detection to the last (9 km, 38.8 s > t_exposure 15 s), so the route must fly
    # t_loss at top speed (13.9 km) between the bands: 55 + 13.9 = 68.9 km at least.
    grid = _grid(bands=[(-gap_m / 2 - 2e3, -gap_m / 2), (gap_m / 2, gap_m / 2 + 2e3)])
    route, = _run(grid, Rules(15.0, 60.0, V_MAX, CRUISE))
    (a0, a1), (b0, b1) = route.tracks
    assert b0 - a1 >= 60.0 and max(a1 - a0, b1 - b0) <= 15.0
    if gap_m > 60.0 * V_MAX:
        assert route.length_m == pytest.approx(60e3, rel=0.005)
    else:
        assert route.length_m >= (60e3 - gap_m + 60.0 * V_MAX) * (1 - 0.005)


def test_the_planner_takes_the_fence_waist_the_search_finds_over_the_way_round(tmp_path):
    # scenarios/fence_waist.yaml: five radars 40 km apart across the route. Round the end
    # of the fence (its last radar at y = 80 km sees 18.6 km) a route must reach |y| >= 98.6
    # km at x = 0: at least 2 sqrt(100^2 + 98.6^2) = 280.9 km. Through a waist between two
    # radars, crossed in one exposure, about 204 km.
    out = solved(SCENARIOS / "fence_waist.yaml", tmp_path / "out", "--set",
                 "solver.corridors=2")
    c = read_columns(out / "trajectory.csv")
    t = c["time_s"].astype(float)
    radars = [(0.0, y * 1e3, 18.6e3, -20.0) for y in (-80, -40, 0, 40, 80)]
    pd = network_pd(c, radars)
    assert pd == pytest.approx(c["pd_network"].astype(float), abs=1e-4)
    tracks = exposures(t, pd)
    assert 1 <= len(tracks) and max(b - a for a, b in tracks) <= 45.0 + 0.2
    flown_km = float(np.sum(np.hypot(np.diff(c["x_km"]), np.diff(c["y_km"]))))
    assert flown_km < 0.8 * 2 * math.hypot(100.0, 98.6)
    summary = json.loads((out / "summary.json").read_text())
    first, *found = summary["schedule"]["corridors"]
    assert len(found) == 2
    chosen = min((c for c in found if c["verdict"] == "won"), key=lambda c: c["objective"])
    assert chosen["tracks"] >= 1
    assert summary["objective"]["value"] == pytest.approx(chosen["objective"])
    assert chosen["flown_km"] == pytest.approx(flown_km, rel=5e-3)
    assert first["objective"] is not None and chosen["objective"] < first["objective"]


@pytest.mark.parametrize("inside_rate, goes_round", [(2.0, True), (1.05, False)])
def test_a_costly_stretch_is_gone_round_only_when_it_costs_more_than_the_detour(
        inside_rate, goes_round):
    # A disc of radius 10 km on the straight 60 km route, not covered, but each second
    # flown in it costs inside_rate. Straight on: (40 + 20 inside_rate) km at cruise;
    # round: 63.4 km at rate 1. Rate 2: 80 km against 63.4, round; rate 1.05: 61 km, on.
    grid = _grid([(0.0, 0.0, 10e3)])
    gx, gy = np.meshgrid(grid.xs, grid.ys, indexing="ij")
    rate = np.where(np.hypot(gx, gy) <= 10e3, inside_rate, 1.0)
    grid = Grid(grid.xs, grid.ys, grid.heights, np.zeros_like(grid.pd), grid.cell_m, 1.0)
    route, = corridors(grid, [(-30e3, 0.0), (30e3, 0.0)], grid.nearest((-30e3, 0.0)), 0.2,
                       1.0, Rules(15.0, 60.0, V_MAX, CRUISE), count=1, rate=rate)
    expected = _around(30e3, 10e3) if goes_round else 60e3
    assert route.length_m == pytest.approx(expected, rel=GRID_ERROR)
    flown = min(_around(30e3, 10e3), (40e3 + 20e3 * inside_rate)) / CRUISE
    assert route.cost == pytest.approx(flown, rel=GRID_ERROR)


def test_the_search_prices_a_second_as_the_objective_does():
    # Scenario 1 (route 180 km, speeds 165-232 m/s, start at 1000 m): the objective's
    # references are the straight route at mid speed, T_ref = 180 km / 198.5 m/s, and the
    # fuel it burns at the start altitude (Eq. 6 with the paper's k1..k3).
    scenario = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    world = build_world(scenario)
    grid = grid_of(scenario, world, cell_m=6000.0, layered=True)
    v_mid = 0.5 * (165.0 + 232.0)
    t_ref = 180e3 / v_mid

    def flow(v, h):
        k1, k2, k3 = (np.polyval(k, h) for k in (PAPER_K1, PAPER_K2, PAPER_K3))
        return k1 * v * v + k2 * v + k3

    def rate(**weights):
        return objective_rate(scenario, world, grid, weights, v_mid)

    assert rate(time=1.0) == pytest.approx(np.full(grid.pd.size, 1.0 / t_ref))
    fuel = flow(v_mid, grid.heights.ravel()) / (flow(v_mid, 1000.0) * t_ref)
    assert rate(fuel=1.0) == pytest.approx(fuel, rel=1e-9)
    pd = grid.pd.ravel()
    quiet = pd <= 0.2
    assert quiet.any() and (~quiet).any()
    stealth = rate(stealth_pd=1.0)
    assert stealth[quiet] == pytest.approx(pd[quiet] / (0.2 * t_ref))
    assert np.all(stealth[~quiet] == 0.0)   # covered points are flown in exposures
    # The mean Pd is over the mission's time: over twice T_ref, half the rate.
    longer = objective_rate(scenario, world, grid, {"stealth_pd": 1.0}, v_mid, 2 * t_ref)
    assert longer == pytest.approx(stealth / 2)


def test_a_corridor_round_a_radar_is_not_planned_when_the_first_plan_between_them_won(
        tmp_path):
    # Scenario 1: the first plan flies between the radars, about 181 km. Round either
    # radar (at y = +-40 km, seen to 35.8 km) a route must reach |y| >= 75.8 km at x = 0:
    # at least 2 sqrt(90^2 + 75.8^2) = 235.3 km, 1.3 times as far, so its time and fuel
    # terms alone come to more than the first plan's whole objective.
    out = solved(SCENARIOS / "paper_scenario1.yaml", tmp_path / "out", "--set",
                 "solver.corridors=3")
    summary = json.loads((out / "summary.json").read_text())
    first, *found = summary["schedule"]["corridors"]
    assert first["verdict"] == "won"
    around = [c for c in found if c["length_km"] >= 2 * math.hypot(90.0, 75.8)]
    assert around
    for c in around:
        assert c["objective"] is None and "not planned" in c["note"]
        assert PLANNED_OVER_ESTIMATE_MIN * c["search_cost"] > first["objective"]
    assert summary["objective"]["value"] == pytest.approx(first["objective"])
