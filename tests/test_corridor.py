"""The stealthy grid route against the geometry of going around a radar's coverage."""

import json
import math

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from radarplan.cli import app
from radarplan.loader import load_scenario
from radarplan.planner.corridor import stealth_path
from radarplan.world import build_world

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
    assert "stealth-route solve" in [s["name"] for s in summary["solver"]["stages"]]
    assert summary["flight"]["distance_km"] > 126.0  # no shortcut through the coverage
    assert summary["verdict"]["max_exposure_s"] <= 15.0
