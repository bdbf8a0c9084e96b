"""The benchmark script keeps working (its numbers are not asserted: machines are noisy)."""

import runpy

import numpy as np
from conftest import ROOT


def test_benchmark_smoke_run():
    bench = runpy.run_path(str(ROOT / "benchmarks" / "run.py"))
    results = bench["main"](["--smoke"])
    e2e = results["end_to_end"][0]
    assert e2e["last_run"]["verdict"] == "won"
    assert e2e["total_s"]["median"] >= e2e["ipopt_s"]["median"] > 0
    case = results["scaling"]["by_radars"][0]
    assert case["iterations"] > 0 and case["peak_rss_mb"] > 0
    variants = {a["variant"]: a for a in results["ablations"]}
    assert set(variants) == {"assembled derivatives, MX (shipped)",
                             "CasADi AD of the whole NLP, SX (before)"}
    # The same NLP whichever way its derivatives are built: the same iterates.
    assert len({a["iterations"] for a in variants.values()}) == 1
    # A sweep whose plans share a solver cache re-uses built NLPs and plans the same.
    fresh, shared = results["reuse"]["fresh"], results["reuse"]["shared"]
    assert not any(p["reused"] for p in fresh["points"])
    assert any(p["reused"] for p in shared["points"][1:])
    assert results["reuse"]["max_objective_gap"] < 1e-6


def test_a_plan_is_handed_on_with_its_legs_ending_at_the_route_points():
    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.stages.pipeline import plan

    path_of = runpy.run_path(str(ROOT / "benchmarks" / "peak_free_source.py"))["path_of"]
    # Exposures on two of its three legs: more phases than legs.
    scenario = load_scenario(ROOT / "tests" / "data" / "loop_small.yaml")
    planned = plan(scenario, build_world(scenario))
    assert len(planned.phases) > len(scenario.route.points()) - 1
    path = path_of(planned)
    points = np.array(scenario.route.points_m())
    assert np.allclose(path.x[:2, 0], points[0, :2], atol=1.0)
    assert len(path.leg_ends) == len(points) - 1
    tolerance = scenario.solver.waypoint_tolerance_m
    for end, point in zip(path.leg_ends, points[1:], strict=True):
        here = [np.interp(end, path.t, row) for row in path.x[:2]]
        assert np.hypot(*(np.array(here) - point[:2])) <= tolerance
    assert np.all(np.diff(path.t) > 0) and path.u.shape == (4, path.t.size)


def test_site_benchmark_keeps_the_sites_near_the_route_and_drops_those_beyond_the_horizon(
        tmp_path):
    # Far sites lie 700 km or more from the origin: over 430 km beyond the flight box,
    # past the 4/3-Earth horizon (about 320 km) of the highest allowed altitude (6000 m).
    bench = runpy.run_path(str(ROOT / "benchmarks" / "sites.py"))
    (row,) = bench["main"](["--sizes", "300", "--out", str(tmp_path / "sites.json")])
    assert row["validate_exit"] == 0
    assert row["radars_kept"] == 2 + row["near_route"] == 22
    assert "kept 20 of 300 sites" in row["notes"][0]
