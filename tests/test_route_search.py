"""The corridor search against closed-form routes and hand-timed track rules."""

import json
import math

import numpy as np
import pytest
from conftest import SCENARIOS, read_columns, solved
from test_reproduction import exposures, network_pd

from radarplan.planner.corridor import Grid
from radarplan.planner.route_search import Rules, corridors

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
    assert first["objective"] is not None and chosen["objective"] < first["objective"]
