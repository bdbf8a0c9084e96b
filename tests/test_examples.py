"""The documented examples run and give the answers they promise."""

import math
import runpy

import pytest
from conftest import ROOT


def _run(name):
    return runpy.run_path(str(ROOT / "examples" / name))


def test_brachistochrone_example():
    times = _run("brachistochrone.py")["main"]()
    assert times == pytest.approx({"lg": 1.8016031, "lgr": 1.8016031}, rel=1e-5)


def test_multiphase_example():
    assert _run("multiphase_rendezvous.py")["main"]() == pytest.approx(2 * math.sqrt(3), rel=1e-6)


def test_api_example(tmp_path):
    import json

    plan = _run("api_example.py")["main"](tmp_path)
    assert plan.won
    frame = plan.to_dataframe()
    # Minimum time with nothing to avoid: straight at the top speed, 200 km at 232 m/s
    # (an upper bound on the speed, so no faster; the climb/turn-free path is the line).
    assert plan.summary["flight"]["distance_km"] == pytest.approx(200.0, rel=2e-3)
    assert plan.summary["flight"]["time_s"] == pytest.approx(200e3 / 232.0, rel=0.02)
    assert frame["time_s"].iloc[-1] <= plan.summary["flight"]["time_s"]
    written = json.loads((tmp_path / "result" / "summary.json").read_text())
    assert written["verdict"]["verdict"] == "won"
    assert sorted(p.suffix for p in (tmp_path / "figures").iterdir()) == [".svg"] * 5


def test_bad_input_through_the_api_is_a_scenario_error(tmp_path):
    import radarplan
    path = tmp_path / "s.yaml"
    path.write_text("name: x\n")
    with pytest.raises(radarplan.ScenarioError) as exc:
        radarplan.solve(path)
    assert "route" in str(exc.value.problems[0])
