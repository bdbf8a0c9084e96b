"""The robustness corpus: generated the same way every time, and its own grid bound right."""

import math
import sys

import numpy as np
import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import corpus  # noqa: E402


def test_the_generator_is_deterministic_and_valid(tmp_path):
    from radarplan.inputs.loader import load_scenario
    corpus.main(["--count", "11", "--only-write", "--out", str(tmp_path / "a")])
    corpus.main(["--count", "11", "--only-write", "--out", str(tmp_path / "b")])
    a = sorted((tmp_path / "a" / "scenarios").iterdir())
    b = sorted((tmp_path / "b" / "scenarios").iterdir())
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    kinds = {p.stem.split("-", 2)[2] for p in a if p.suffix == ".yaml"}
    assert len(kinds) == 11
    for p in a:
        if p.suffix == ".yaml":
            load_scenario(p)   # every generated scenario is valid input


def test_the_new_kinds_are_valid_input_and_as_long_as_they_say(tmp_path):
    from radarplan.inputs.loader import load_scenario
    count = len(corpus.KIND_SETS["all"])
    corpus.main(["--count", str(count), "--kinds", "all", "--only-write", "--out",
                 str(tmp_path)])
    paths = {p.stem.split("-", 2)[2]: p for p in (tmp_path / "scenarios").glob("*.yaml")}
    assert set(paths) >= {k.replace("_", "-") for k in corpus.NEW_KINDS}
    transit = load_scenario(paths["long-transit"])
    points = np.array(transit.route.points_m())
    length_km = np.hypot(*np.diff(points[:, :2], axis=0).T).sum() / 1e3
    assert 500 <= length_km <= 1500 * 1.01 and 10 <= len(transit.radars) <= 40
    loop = load_scenario(paths["targets-loop"])
    assert 3 <= len(loop.route.waypoints) <= 5
    assert loop.route.start.x_km == loop.route.end.x_km == 0.0
    horizon = load_scenario(paths["horizon"])
    assert horizon.origin is not None and horizon.world.earth == "sphere"


def test_the_table_names_a_scenario_by_its_file_wherever_the_run_put_it(tmp_path):
    folder = tmp_path / "out" / "scenarios"
    where = (f"{folder.resolve()}/", f"{folder}/")
    said = f"{folder}/corpus-22-layout.yaml: infeasible, no plan can win"
    assert corpus._named(said, where) == "corpus-22-layout.yaml: infeasible, no plan can win"
    relative = "out/scenarios/corpus-22-layout.yaml: x"
    assert corpus._named(relative, ("/elsewhere/", "out/scenarios/")) == "corpus-22-layout.yaml: x"


def test_grid_bound_goes_round_a_disc_by_tangent_arc_tangent():
    # One radar on the route's midpoint; at the 6000 m ceiling its quiet-aspect (-20 dBsm)
    # p_low coverage is a disc of radius sqrt(R^2 - h^2) with R its 30 km reference range.
    # Around it from 100 km either side: 2 sqrt(d^2 - r^2) + r (pi - 2 acos(r / d)).
    scenario = {"radars": [{"name": "R", "x_km": 0, "y_km": 0,
                            "detection": {"range_km": 30.0, "rcs_dbsm": -20, "pd": 0.2}}],
                "route": {"start": {"x_km": -100, "y_km": 0}, "end": {"x_km": 100, "y_km": 0}}}
    r, d = math.sqrt(30.0**2 - 6.0**2), 100.0
    exact = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    bound = corpus.grid_bound_km(scenario, None, cell_km=0.5)
    # 16 directions and cell centres: a grid route runs a few per cent over the continuum.
    assert bound == pytest.approx(exact, rel=0.04)
    assert bound > 200.0   # the straight line is covered


def test_grid_bound_is_none_when_a_point_sits_in_coverage():
    scenario = {"radars": [{"name": "R", "x_km": 0, "y_km": 5,
                            "detection": {"range_km": 30.0, "rcs_dbsm": -20, "pd": 0.2}}],
                "route": {"start": {"x_km": -100, "y_km": 0}, "end": {"x_km": 0, "y_km": 0}}}
    assert corpus.grid_bound_km(scenario, None) is None
    assert np.isfinite(corpus.grid_bound_km({**scenario, "radars": []}, None))


def _recomputed_pd(frame, scenario, table):
    """Network Pd from the CSV's positions and heading, by the test's own radar equation
    and RCS interpolation (scipy's periodic spline for tables)."""
    from scipy.interpolate import CubicSpline
    if table is not None:
        az, db = np.array(table).T
        rcs_db = CubicSpline(az, db, bc_type="periodic")
    else:
        from radarplan.physics.models.rcs import Peak, PeaksRcs
        rcs_db = PeaksRcs(-20.0, (Peak(60, 13.01, 2), Peak(180, 10, 2), Peak(300, 13.01, 2))).dbsm_at
    x, y = frame["x_km"].to_numpy() * 1e3, frame["y_km"].to_numpy() * 1e3
    h, heading = frame["h_m"].to_numpy(), np.radians(frame["heading_deg"].to_numpy())
    miss = np.ones(len(frame))
    for r in scenario["radars"]:
        rx, ry = r["x_km"] * 1e3, r["y_km"] * 1e3
        azimuth = np.degrees(heading - np.arctan2(ry - y, rx - x)) % 360.0
        sigma = 10 ** (rcs_db(azimuth) / 10)
        snr0 = math.log(1e-6) / math.log(0.2) - 1
        r2 = (x - rx) ** 2 + (y - ry) ** 2 + h**2
        snr = snr0 * ((r["detection"]["range_km"] * 1e3) ** 2 / r2) ** 2 * sigma / 0.01
        miss *= 1 - np.exp(math.log(1e-6) / (1 + snr))
    return 1 - miss


@pytest.mark.parametrize("name", ["corpus-00-layout", "corpus-08-table-spikes",
                                  "corpus-09-table-no-quiet"])
def test_fast_corpus_cases_win_and_keep_the_rules_recomputed_from_the_csv(tmp_path, name):
    corpus.main(["--count", "11", "--only-write", "--out", str(tmp_path)])
    _wins_and_keeps_the_rules(tmp_path / "scenarios" / f"{name}.yaml", tmp_path / "out")


def test_a_fence_gap_whose_two_sides_cross_their_peaks_in_different_exposures(tmp_path):
    # Six radars across the route, the straight line through the 77 km gap outside their
    # quiet-aspect coverage but inside their peaks' reach: the starboard radars' aspects
    # cross a peak one way, the port ones' the other, and a turn moves them all alike. The
    # schedule placed at the guess's own crossings gave no plan within 180 s.
    corpus.main(["--count", "36", "--only-write", "--out", str(tmp_path)])
    path = tmp_path / "scenarios" / "corpus-35-fence-gap.yaml"
    _wins_and_keeps_the_rules(path, tmp_path / "out")
    tracks = pytest.importorskip("pandas").read_csv(tmp_path / "out" / "trajectory.csv")
    assert (tracks["phase_kind"] == "exposure").any()


def test_a_small_multi_target_loop_wins_and_keeps_the_rules_recomputed_from_the_csv(tmp_path):
    # R1 lies 27.2 km from leg 1's line and R2 22 km from leg 2's: inside the 31.7 km the
    # -7 dBsm peak reaches, outside the 15 km of the quiet aspect: both legs need exposures.
    _wins_and_keeps_the_rules(ROOT / "tests" / "data" / "loop_small.yaml", tmp_path / "out")
    tracks = pytest.importorskip("pandas").read_csv(tmp_path / "out" / "trajectory.csv")
    assert {1, 2} <= set(tracks.loc[tracks["phase_kind"] == "exposure", "leg"])


def _wins_and_keeps_the_rules(path, out):
    """Solve ``path``; its plan wins, and the Pd recomputed from the CSV by the test's own
    radar equation keeps every track within t_exposure."""
    import csv as csv_module

    import yaml
    from typer.testing import CliRunner

    from radarplan.app.cli import app
    pd = pytest.importorskip("pandas")
    scenario = yaml.safe_load(path.read_text())
    table = None
    if "uav" in scenario and "rcs" in scenario["uav"]:
        with (path.parent / scenario["uav"]["rcs"]["file"]).open() as fh:
            table = [(float(a), float(v)) for a, v in list(csv_module.reader(fh))[1:]]
    result = CliRunner().invoke(app, ["solve", str(path), "-o", str(out), "-q", "--no-plots"])
    assert result.exit_code == 0, result.output
    _keeps_the_rules(pd.read_csv(out / "trajectory.csv"), scenario, table)


def _keeps_the_rules(frame, scenario, table):
    pd_net = _recomputed_pd(frame, scenario, table)
    assert pd_net == pytest.approx(frame["pd_network"].to_numpy(), abs=2e-3)
    t = frame["time_s"].to_numpy()
    above = pd_net > 0.2
    edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(int), [0]])))
    tracks = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        start, end = t[max(a - 1, 0)], t[min(b, t.size - 1)]
        if tracks and start - tracks[-1][1] < 60.0:
            tracks[-1][1] = end
        else:
            tracks.append([start, end])
    assert max((b - a for a, b in tracks), default=0.0) <= 15.0 + 0.2


def test_a_loop_planned_leg_by_leg_is_one_flyable_flight_that_keeps_the_rules(tmp_path):
    # corpus-12 (lost as one route within 180 s): each leg planned alone from the last
    # one's end, then joined. The joined flight keeps every rule across the waypoints
    # (Pd recomputed by the test's own radar equation), and at each waypoint flies on
    # with no step in heading or speed.
    import yaml

    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.stages.legs import plan_by_legs
    from radarplan.planning.stages.pipeline import Options, _plan
    from radarplan.planning.stages.session import PlannerSession
    from radarplan.results.writer import write_trajectory
    pd = pytest.importorskip("pandas")
    corpus.main(["--count", "13", "--only-write", "--out", str(tmp_path)])
    path = tmp_path / "scenarios" / "corpus-12-loop.yaml"
    # On a flat Earth with the antennas on the ground, as the test's radar equation has it.
    overrides = ["solver.planning_budget_s=180", "world.earth=flat",
                 *(f"radars.{k}.antenna_height_m=0" for k in range(5))]
    scenario = load_scenario(path, overrides)
    world, weights = build_world(scenario), scenario.objective.resolved()

    def plan_leg(sub, reporter, lead):
        return _plan(PlannerSession(sub, world, weights, reporter, None, lead),
                     Options(reporter=reporter, lead_in_s=lead))
    plan = plan_by_legs(PlannerSession(scenario, world, weights), plan_leg)
    assert plan.won, plan.verdict.reasons
    assert {ph.leg for ph in plan.schedule.phases} == {0, 1, 2}
    csv_path = tmp_path / "trajectory.csv"
    with csv_path.open("w", newline="") as fh:
        write_trajectory(plan, fh)
    frame = pd.read_csv(csv_path)
    _keeps_the_rules(frame, yaml.safe_load(path.read_text()), None)
    phases = plan.result.phases
    joins = [k for k in range(len(phases) - 1)
             if plan.schedule.phases[k].leg != plan.schedule.phases[k + 1].leg]
    assert len(joins) == 2
    for k in joins:
        end, start = phases[k].x[:, -1], phases[k + 1].x[:, 0]
        assert np.hypot(*(start[:2] - end[:2])) < 1.0
        assert abs(math.remainder(start[4] - end[4], 2 * math.pi)) < math.radians(0.5)
        assert abs(start[3] - end[3]) < 0.5


def test_the_no_rules_plan_from_the_peak_free_optimum_is_a_better_optimum_of_the_real_one(
        tmp_path):
    # corpus-00's peaks put bumps in the stealth-Pd term wherever a node sees a radar on
    # one, and the solve from straight legs stops among them; from the peak-free optimum
    # it reaches a lower value of the same problem (not the peak-free one's: re-solved on
    # the real RCS from itself, it stays put).
    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning import ocp
    from radarplan.planning.stages import starts
    from radarplan.planning.stages.session import PlannerSession
    corpus.main(["--count", "1", "--only-write", "--out", str(tmp_path)])
    scenario = load_scenario(tmp_path / "scenarios" / "corpus-00-layout.yaml")
    session = PlannerSession(scenario, build_world(scenario), scenario.objective.resolved())
    free, direct = starts.no_rules_solve(session)
    kept = starts.no_rules_restart(session, free, direct)
    assert kept is not direct and kept.objective < direct.objective - 1e-3
    again = ocp.solve(session.problem(free), guess=kept)
    assert again.success and again.objective == pytest.approx(kept.objective, rel=1e-4)


def test_the_taut_never_exposed_route_round_a_disc_is_tangent_arc_tangent(tmp_path):
    # As above at the start's 1000 m: r = sqrt(30^2 - 1^2).  The taut route is flyable, so
    # it may not come in under the continuum's length, and pulled taut it should not run
    # more than a fraction of a per cent over it, where the grid's own route runs more.
    import exposures
    path = tmp_path / "disc.yaml"
    path.write_text("name: disc\nworld: {earth: flat}\nradars:\n"
                    "  - {name: R, x_km: 0, y_km: 0, antenna_height_m: 0,\n"
                    "     detection: {range_km: 30, rcs_dbsm: -20, pd: 0.2}}\n"
                    "route:\n  start: {name: A, x_km: -100, y_km: 0, altitude_m: 1000}\n"
                    "  end: {name: B, x_km: 100, y_km: 0}\n")
    r, d = math.sqrt(30.0**2 - 1.0), 100.0
    exact = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    never = exposures.shortest(path, 1000.0, [], [])["rows"][0]
    assert never["longest_track_s"] == 0.0 and never["tracks"] == 0
    assert exact * (1 - 1e-4) <= never["taut_km"] <= exact * 1.005
    assert never["length_km"] > never["taut_km"]
