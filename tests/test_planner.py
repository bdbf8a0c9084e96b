"""The radar-game planner end to end, checked from its outputs with independent code."""

import json
import math

import numpy as np
import pytest
import yaml
from conftest import ROOT, SCENARIOS, read_columns
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.inputs.loader import load_scenario
from radarplan.inputs.scenario import PhaseKind
from radarplan.physics.models.rcs import Peak, PeaksRcs
from radarplan.physics.world import build_world
from radarplan.planning.stages.formulation import references
from radarplan.planning.stages.types import PhasePlan, Schedule

runner = CliRunner()
SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"


def _solve(tmp_path, scenario, *args):
    out = tmp_path / "out"
    result = runner.invoke(app, ["solve", str(scenario), "-o", str(out), "--quiet", *args])
    return result, out


def _intervals_above(t, values, level):
    above = values > level
    out, start = [], None
    for i, a in enumerate(above):
        if a and start is None:
            start = t[max(i - 1, 0)]
        if not a and start is not None:
            out.append((start, t[i]))
            start = None
    if start is not None:
        out.append((start, t[-1]))
    return out


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("small")
    result, out = _solve(tmp, SMALL)
    return result, out


def test_small_scenario_wins(small_run):
    result, out = small_run
    assert result.exit_code == 0, result.output
    assert "won" in result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"]["verdict"] == "won"
    assert summary["schedule"]["exposure_phases"] >= 1


def test_small_scenario_rules_hold_when_rederived_from_the_csv(small_run):
    # Recompute the detection from the CSV's positions and heading with textbook
    # formulas (numpy atan2, Swerling I, the paper's peaks), then check the game's rules.
    _, out = small_run
    c = read_columns(out / "trajectory.csv")
    t = c["time_s"].astype(float)
    x, y, h = c["x_km"].astype(float) * 1e3, c["y_km"].astype(float) * 1e3, c["h_m"].astype(float)
    heading = np.radians(c["heading_deg"].astype(float))
    bearing = np.arctan2(15e3 - y, 0.0 - x)
    azimuth = np.degrees(heading - bearing) % 360.0
    rcs = PeaksRcs(-20.0, (Peak(60, 13.01, 2), Peak(180, 10, 2), Peak(300, 13.01, 2)))
    sigma = 10 ** (rcs.dbsm_at(azimuth) / 10)
    snr0 = math.log(1e-6) / math.log(0.2) - 1
    r2 = x**2 + (y - 15e3) ** 2 + h**2
    pd = np.exp(math.log(1e-6) / (1 + snr0 * (10e3**2 / r2) ** 2 * sigma / 0.01))
    assert pd == pytest.approx(c["pd_network"].astype(float), abs=1e-4)
    assert np.max(np.abs(azimuth - c["azimuth_deg_R1"].astype(float) + 180) % 360 - 180) < 1e-3
    exposures = _intervals_above(t, pd, 0.2)
    assert exposures, "the peak sweep past the radar must show as an exposure"
    # A radar keeps its track through gaps shorter than t_loss: merge those, then time them.
    tracks = [list(exposures[0])]
    for a, b in exposures[1:]:
        if a - tracks[-1][1] < 60.0:
            tracks[-1][1] = b
        else:
            tracks.append([a, b])
    assert max(b - a for a, b in tracks) <= 15.0 + 0.2
    assert math.hypot(x[0] + 30e3, y[0]) < 1.0 and math.hypot(x[-1] - 30e3, y[-1]) < 500.0
    v = c["v_mps"].astype(float)
    assert v.min() >= 165 * 0.995 and v.max() <= 232 * 1.005
    assert np.all(np.abs(c["n_y_g"].astype(float)) <= 4 + 1e-6)
    # A uniform 10 Hz clock, readable as it is.
    dt = np.diff(t)
    assert dt == pytest.approx(0.1, abs=1e-9)
    # Kinematics: the positions follow the speed and heading columns, except across a
    # phase start, where the flight restarts from the plan's state (a seam the verifier
    # holds within the waypoint tolerance).
    gamma = np.radians(c["gamma_deg"].astype(float))
    starts = [p["t0_s"] for p in json.loads((out / "summary.json").read_text())
              ["schedule"]["phases"][1:]]
    ok = np.array([not any(a < s <= b for s in starts)
                   for a, b in zip(t[:-1], t[1:], strict=True)])
    mid = lambda a: 0.5 * (a[1:] + a[:-1])  # noqa: E731
    vx = mid(v * np.cos(gamma) * np.cos(heading))
    assert np.diff(x)[ok] / dt[ok] == pytest.approx(vx[ok], abs=0.5)


def test_scenario1_min_fuel_without_radar_rules_is_rejected(tmp_path):
    result, out = _solve(tmp_path, SCENARIOS / "paper_scenario1.yaml", "--objective", "min_fuel",
                         "--no-radar-rules")
    assert result.exit_code == 3, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"]["verdict"] == "lost"
    assert summary["verdict"]["max_exposure_s"] > 15.0
    c = read_columns(out / "trajectory.csv")
    assert np.max(np.abs(c["y_km"].astype(float))) < 10.0  # near-straight
    exposures = _intervals_above(c["time_s"].astype(float), c["pd_network"].astype(float), 0.2)
    assert max(b - a for a, b in exposures) > 15.0


def test_scenario1_integrated_with_the_rules_wins(tmp_path):
    result, out = _solve(tmp_path, SCENARIOS / "paper_scenario1.yaml", "--candidates", "1")
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["verdict"]["max_exposure_s"] <= 15.0
    assert summary["verdict"]["n_exposures"] >= 2  # the two radars' peaks, 60 s apart


def _scenario(tmp_path, **changes):
    data = yaml.safe_load(SMALL.read_text())
    for path, value in changes.items():
        node = data
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
        node[keys[-1]] = value
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(data))
    return p


def test_far_radar_needs_no_exposure(tmp_path):
    path = _scenario(tmp_path, **{"radars": [{"name": "far", "x_km": 0, "y_km": 900,
                                              "detection": {"range_km": 10, "rcs_dbsm": -20,
                                                            "pd": 0.2}}]})
    result, out = _solve(tmp_path, path)
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["schedule"]["exposure_phases"] == 0
    assert summary["verdict"]["n_exposures"] == 0


def test_radar_beside_a_waypoint_is_diagnosed(tmp_path):
    path = _scenario(tmp_path, **{"route.waypoints": [{"name": "T", "x_km": 0, "y_km": 12}]})
    result, out = _solve(tmp_path, path)
    assert result.exit_code == 4
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in result.output
    assert "leg 1 (A -> T)" in lines[0] and "'R1'" in lines[0] and "t_exposure" in lines[0]
    assert not (out / "trajectory.csv").exists()


def test_route_too_long_for_the_time_allowed(tmp_path):
    result, _ = _solve(tmp_path, _scenario(tmp_path, **{"route.max_duration_s": 100}))
    assert result.exit_code == 4 and "max_duration_s" in result.output


def test_bad_objective_flag(tmp_path):
    result, _ = _solve(tmp_path, SMALL, "--objective", "fastest")
    assert result.exit_code == 2


def test_objective_normalisation_is_scale_free(tmp_path):
    # The same geometry at ten times the size: the references grow tenfold, so a plan of
    # the same shape has the same normalised terms and a preset means the same thing.
    small = load_scenario(SMALL)
    data = yaml.safe_load(SMALL.read_text())
    for p in (data["route"]["start"], data["route"]["end"]):
        p["x_km"] *= 10
    big_path = tmp_path / "big.yaml"
    big_path.write_text(yaml.safe_dump(data))
    big = load_scenario(big_path)
    a, b = references(small, build_world(small)), references(big, build_world(big))
    assert b.time_s / a.time_s == pytest.approx(10.0)
    assert b.fuel_kg / a.fuel_kg == pytest.approx(10.0)
    assert a.p == b.p == 0.2


def test_manual_phases_override_the_scheduler(tmp_path):
    path = _scenario(tmp_path, **{"route.end.phases": ["stealth", "exposure", "stealth",
                                                       "exposure", "stealth"]})
    result, out = _solve(tmp_path, path)
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["schedule"]["chosen"] == "leg 1: S E S E S"
    assert [c["label"] for c in summary["schedule"]["candidates"]] == ["manual (scenario phases)"]


@pytest.mark.parametrize("phases, fragment", [(["exposure", "stealth"], "must be stealth"),
                                              (["stealth", "exposure", "exposure"], "in a row")])
def test_bad_manual_phases_are_input_errors(tmp_path, phases, fragment):
    result, _ = _solve(tmp_path, _scenario(tmp_path, **{"route.end.phases": phases}))
    assert result.exit_code == 2 and fragment in result.output


def test_leg_too_fast_for_the_speed_bounds(tmp_path):
    path = _scenario(tmp_path, **{"route.end.arrival_max_s": 200})
    result, _ = _solve(tmp_path, path)
    assert result.exit_code == 4
    assert "leg 1 (A -> B)" in result.output and "speed_max_mps" in result.output


def test_arrival_deadline_is_met(tmp_path):
    # 60 km by 280 s needs 214 m/s on average: feasible, and the plan must honour it.
    result, out = _solve(tmp_path, _scenario(tmp_path, **{"route.end.arrival_max_s": 280}))
    assert result.exit_code == 0, result.output
    assert json.loads((out / "summary.json").read_text())["flight"]["time_s"] <= 280.5


def test_scenario_without_radars(tmp_path):
    path = _scenario(tmp_path, radars=[])
    result, out = _solve(tmp_path, path, "--no-plots")
    assert result.exit_code == 0, result.output
    c = read_columns(out / "trajectory.csv")
    assert "pd_R1" not in c and np.all(c["pd_network"].astype(float) == 0.0)


def test_output_path_that_is_a_file(tmp_path):
    target = tmp_path / "taken"
    target.write_text("")
    result = runner.invoke(app, ["solve", str(SMALL), "-o", str(target)])
    assert result.exit_code == 2 and "not a directory" in result.output


def test_the_planning_budget_bounds_the_whole_run(tmp_path):
    # A budget far too short: the first solve gets only what is left of it and stops;
    # no later stage starts, and the answer says no plan was found, not that none exists.
    import time
    path = _scenario(tmp_path, **{"solver.schedule_candidates": 3, "solver.planning_budget_s": 0.5,
                                  "solver.candidate_search": "all"})
    start = time.perf_counter()
    result, out = _solve(tmp_path, path, "--no-plots")
    assert result.exit_code == 4, result.output
    assert "within the budget" in result.output and "not a proof" in result.output
    # A bound on a runaway, not a speed figure: the budget plus one NLP build.
    assert time.perf_counter() - start < 30.0


def test_a_run_whose_every_stage_fails_early_says_the_budget_was_not_what_ended_it(tmp_path):
    # Five IPOPT iterations per solve cannot converge: the run stops within seconds of a
    # 900 s budget, and the answer says how much of it was left.
    import re
    path = _scenario(tmp_path, **{"solver.max_iterations": 5})
    result, _ = _solve(tmp_path, path, "--no-plots")
    assert result.exit_code == 4, result.output
    left = re.search(r"no plan found with (\d+) s of the budget left", result.output)
    assert left is not None and 800 < int(left.group(1)) <= 900, result.output
    assert "within the budget" not in result.output


def test_a_corridor_share_is_its_fraction_of_what_is_left_and_never_more():
    from radarplan.planning.stages.session import PlannerSession

    scenario = load_scenario(SMALL)
    scenario = scenario.model_copy(update={"solver": scenario.solver.model_copy(
        update={"planning_budget_s": 100.0})})
    session = PlannerSession(scenario, build_world(scenario), scenario.objective.resolved())
    session.budget.charge(20.0)                  # 80 s left of the run's 100 s
    session.share(0.25)                          # a quarter of that: 20 s
    assert session.remaining_s() == 20.0
    assert "share" in session.budget_name()
    session.budget.charge(30.0)                  # 10 s past the share's end
    assert session.remaining_s() == -10.0
    session.share(1.0)                           # the whole rest again
    assert session.remaining_s() == 50.0
    assert session.budget_name() == "planning budget 100 s"


def test_a_stalled_solve_is_stopped_with_its_reason():
    from radarplan.planning.stages.budget import StallWatch
    watch = StallWatch()
    # Halving a little faster than once a window: progress, never stopped.
    every = 0.8 * StallWatch.WINDOW
    assert not any(watch.stalled({"infeasibility": 10.0 * 0.5 ** (k / every)})
                   for k in range(600))
    stuck = StallWatch()
    fired = [k for k in range(600) if stuck.stalled({"infeasibility": 0.3 + 0.01 * (k % 7),
                                                     "worst": "leg1_stealth1 path pd_limit"})]
    # Flat at about 0.3 from the start: stopped at the first check, at WARMUP.
    assert fired and fired[0] == StallWatch.WARMUP - 1
    assert "pd_limit" in stuck.why and "no progress" in stuck.why
    feasible = StallWatch()
    assert not any(feasible.stalled({"infeasibility": 1e-4}) for _ in range(600))


def test_the_stall_rules_count_iterations_and_never_read_a_clock(monkeypatch):
    import time

    from radarplan.planning.stages import budget
    # A run flat at 0.21 is stopped at the first check, at WARMUP, however long each of
    # its iterations took: with a clock that jumps 10 s between calls, the same iteration
    # (a rule that read the clock would make the plan depend on the machine's load).
    def run() -> int:
        watch = budget.StallWatch()
        return next(k for k in range(600) if watch.stalled({"infeasibility": 0.21}))

    quiet = run()
    now = [0.0]

    def slow_clock() -> float:
        now[0] += 10.0
        return now[0]

    monkeypatch.setattr(time, "perf_counter", slow_clock)
    monkeypatch.setattr(time, "monotonic", slow_clock)
    assert run() == quiet == budget.StallWatch.WARMUP - 1


# Measured on the reference machine (docs/performance.md, "The work clock"): KKT
# non-zeros, iterations and IPOPT's own ms per iteration of 11 NLPs.
MEASURED_ITERATIONS = [(34_763, 16, 14.8), (34_763, 23, 22.7), (34_763, 149, 22.3),
                       (71_373, 71, 64.9), (72_453, 26, 54.5), (87_517, 80, 90.7),
                       (88_717, 34, 97.5), (104_331, 216, 112.4), (281_921, 106, 247.6),
                       (362_595, 121, 442.6), (368_055, 284, 468.5)]


def test_an_iteration_is_charged_what_it_took_on_the_reference_machine():
    from radarplan.planning.stages.budget import iteration_cost_s
    ratios = [iteration_cost_s(n) / (ms / 1e3) for n, _, ms in MEASURED_ITERATIONS]
    assert all(0.8 <= r <= 1.7 for r in ratios), ratios
    counted = sum(it * iteration_cost_s(n) for n, it, _ in MEASURED_ITERATIONS)
    measured = sum(it * ms / 1e3 for _, it, ms in MEASURED_ITERATIONS)
    assert counted == pytest.approx(measured, rel=0.02)
    # More non-zeros, more than proportionally more (fill-in); nothing, nothing.
    assert iteration_cost_s(200_000) > 2 * iteration_cost_s(100_000)
    assert iteration_cost_s(0) == 0.0


def test_search_stops_at_the_first_won_candidate_unless_asked_for_all(tmp_path):
    # The small scenario's proposal wins; it has two neighbours (windows shifted either way).
    def tried(sub, **changes):
        path = _scenario(tmp_path, **{"solver.schedule_candidates": 3, **changes})
        _, out = _solve(tmp_path / sub, path, "--no-plots")
        return json.loads((out / "summary.json").read_text())["schedule"]["candidates"]

    first = tried("a")
    assert len(first) == 1 and first[0]["verdict"] == "won"
    every = tried("b", **{"solver.candidate_search": "all"})
    assert len(every) > 1
    assert every[0]["objective"] == pytest.approx(first[0]["objective"], rel=1e-6)


def test_relaxed_p_low_reuses_the_full_solves_nlp_with_the_bound_moved():
    # The continuation's relaxed level 0.5 keeps the 2 % margin: Pd <= 0.49 on every
    # stealth node, set on the NLP already built (nothing is built again).
    from radarplan.planning import ocp
    from radarplan.planning.ocp.bounds import scaled_bounds
    from radarplan.planning.stages import guess as guesses
    from radarplan.planning.stages.formulation import (
        PD_LIMIT,
        build_problem,
        stealth_pd_bound,
    )

    scenario = load_scenario(ROOT / "tests" / "data" / "small_crossing.yaml")
    world = build_world(scenario)
    schedule = Schedule([PhasePlan(PhaseKind.STEALTH, 0, 300.0)])
    problem = build_problem(scenario, world, schedule, weights=scenario.objective.resolved(),
                            refs=references(scenario, world))
    first = ocp.solve(problem, guess=guesses.straight_line(scenario, schedule), max_iterations=2)
    relaxed = ocp.Bounds(path={PD_LIMIT: (-np.inf, stealth_pd_bound(0.5))})
    again = ocp.solve(problem, guess=first, reuse=first, bounds=relaxed, max_iterations=2)
    tr = again.transcription
    assert tr is first.transcription and tr.solver is first.transcription.solver
    rows = [k for k, label in enumerate(tr.g_labels) if label.endswith(f"path {PD_LIMIT}")]
    _, _, _, ubg = scaled_bounds(tr, relaxed)
    assert len(rows) == tr.layouts[0].n_col
    assert np.allclose(ubg[rows] * tr.g_scale[rows], 0.49)
    assert np.allclose(tr.ubg[rows] * tr.g_scale[rows], 0.2 * 0.98)   # its own bound kept


def test_nothing_to_avoid_skips_the_radar_stages_at_the_same_optimum(tmp_path):
    # One radar 300 km off a 200 km leg: the no-rules plan wins, so it is the optimum with
    # the rules too.  Forcing the radar stages (manual phases) must reach the same value.
    far = SCENARIOS / "far_radar.yaml"
    result, out = _solve(tmp_path, far, "--json", "--no-plots")
    assert result.exit_code == 0, result.output
    quick = json.loads((out / "summary.json").read_text())
    assert [s["name"] for s in quick["solver"]["stages"]] == ["no-rules solve", "verify"]
    assert quick["verdict"]["n_exposures"] == 0
    forced_out = tmp_path / "forced"
    forced = runner.invoke(app, ["solve", str(far), "-o", str(forced_out), "-q", "--no-plots",
                                 "--set", "route.end.phases=[stealth]"])
    assert forced.exit_code == 0, forced.output
    full = json.loads((forced_out / "summary.json").read_text())
    assert "sectors" in [s["name"] for s in full["solver"]["stages"]]
    assert quick["objective"]["value"] == pytest.approx(full["objective"]["value"], rel=1e-4)


def test_a_sectors_plan_that_meets_the_rules_is_the_full_optimum(monkeypatch):
    # On the small crossing the sectors step already keeps every Pd limit with no end
    # window binding, so the full step is skipped; forcing it must not find better.
    from radarplan.planning.stages import pipeline, session
    scenario = load_scenario(SMALL)
    world = build_world(scenario)
    skipped = pipeline.plan(scenario, world)
    assert "full rules already met: full solve skipped" in skipped.continuation
    monkeypatch.setattr(session.PlannerSession, "meets_pd_limits", lambda *a, **k: False)
    forced = pipeline.plan(scenario, world)
    assert "full solve" in [s.name for s in forced.stages]
    assert skipped.won and forced.won
    assert skipped.result.objective <= forced.result.objective * (1 + 1e-5)


def test_a_candidate_whose_sectors_step_fails_goes_no_further():
    from types import SimpleNamespace

    from radarplan.planning.stages.continuation import continue_to_full_rules
    tried = []

    def solve(problem, guess, label, **kwargs):
        tried.append(label)
        return SimpleNamespace(success=False)
    result, steps = continue_to_full_rules(lambda **kw: kw, solve, None, [300.0, 600.0], 0.2,
                                           lambda text: None)
    assert tried == ["sectors"] and not result.success and steps == []


def test_the_full_rules_are_tried_again_only_from_a_relaxed_plan_that_converged():
    from types import SimpleNamespace

    from radarplan.planning.stages.continuation import continue_to_full_rules
    from radarplan.planning.stages.formulation import PD_LIMIT

    def run(converges):
        tried = []

        def solve(problem, guess, label, **kwargs):
            tried.append(label)
            return SimpleNamespace(success=label in converges)
        def build(**overrides):
            return SimpleNamespace(phases=[SimpleNamespace(
                path=[SimpleNamespace(name=PD_LIMIT)])])
        continue_to_full_rules(build, solve, None, [300.0, 600.0], 0.2, lambda text: None)
        return tried

    relaxing = ["sectors", "full solve", "relaxed p_low 0.5", "relaxed p_low 0.3"]
    # A failed level ends the ladder: the next, tighter one would start where it did.
    assert run({"sectors"}) == relaxing[:3]
    assert run({"sectors", "relaxed p_low 0.3"}) == relaxing[:3]
    assert run({"sectors", "relaxed p_low 0.5"}) == relaxing + ["full solve"]


def test_a_solve_that_is_feasible_and_only_optimising_is_not_called_stalled():
    from radarplan.planning.stages.budget import StallWatch
    # Feasible to 1e-5 from early on, the violation wobbling as the objective improves:
    # no window can "halve the best before", yet nothing is stuck.
    watch = StallWatch()
    assert not any(watch.stalled({"infeasibility": 1e-5 * (2 + (k % 5)) if k > 20 else 1.0})
                   for k in range(900))


def test_a_feasible_solve_whose_objective_has_settled_is_stopped_as_acceptable():
    from radarplan.planning.stages.budget import StallWatch
    # As a fence's full solve did: feasible to 6e-5 with a spike to 7e-3 every 25
    # iterations, the objective still to 1e-8 of its size.
    def info(k, objective):
        return {"infeasibility": 7e-3 if k % 25 == 0 else 6e-5, "objective": objective}
    watch = StallWatch()
    fired = next(k for k in range(2000) if watch.stalled(info(k, 1.98464 + 1e-9 * (k % 3))))
    assert watch.settled and fired == StallWatch.FINAL.iterations - 1
    assert "settled" in watch.why
    # Still improving, by 1e-7 of its size per iteration: 1e-5 over the window.
    improving = StallWatch()
    assert not any(improving.stalled(info(k, 2.0 * (1.0 - 1e-7 * k))) for k in range(2000))
    # Flat, but not feasible to IPOPT's constr_viol_tol: not settled.
    loose = StallWatch()
    assert not any(loose.stalled({"infeasibility": 5e-4, "objective": 2.0})
                   for k in range(2000))
    assert not loose.settled


def test_a_rough_step_is_called_settled_sooner_and_looser():
    from radarplan.planning.stages.budget import StallWatch
    # Feasible to 5e-4, the objective wobbling by 0.1 % of its size: the sectors step's
    # plan, which only starts the full solve.  Settled once ROUGH.iterations are in;
    # never for a final step, whose objective must be still to 1e-6 of its size.
    def info(k):
        return {"infeasibility": 5e-4, "objective": 2.9 * (1.0 + 1e-3 * (k % 2))}
    rough = StallWatch(rough=True)
    fired = next(k for k in range(2000) if rough.stalled(info(k)))
    assert rough.settled and not rough.fired and fired == StallWatch.ROUGH.iterations - 1
    final = StallWatch()
    assert not any(final.stalled(info(k)) for k in range(2000))
    # Wobbling by 0.5 %: still at work on its objective, rough or not.
    wide = StallWatch(rough=True)
    assert not any(wide.stalled({**info(k), "objective": 2.9 * (1.0 + 5e-3 * (k % 2))})
                   for k in range(2000))


def _planned(overrides, cache=None):
    from radarplan.planning.stages.pipeline import Options, plan

    s = load_scenario(SMALL, overrides)
    return plan(s, build_world(s), Options(cache=cache))


def test_a_shared_solver_cache_gives_the_fresh_plans_and_rebuilds_on_a_new_structure():
    from radarplan.planning import ocp

    cache = ocp.SolverCache()
    first = _planned([], cache)
    again = _planned([], cache)
    solved = [s for s in again.stages if s.iterations]
    assert solved and all(s.reused for s in solved)
    assert again.result.objective == first.result.objective
    # A moved radar is a new value of the same NLP's parameters: re-used, and the plan
    # is the one a fresh build finds for the moved radar, not the old one.
    moved = ["radars.0.x_km=4"]
    cached, fresh = _planned(moved, cache), _planned(moved)
    assert any(s.reused for s in cached.stages)
    assert cached.result.objective == pytest.approx(fresh.result.objective, rel=1e-9)
    assert abs(cached.result.objective - first.result.objective) > 1e-6
    # Another radar, another RCS, another mesh: new structures, built afresh.
    radar = "{name: R%d, x_km: 0, y_km: %d, detection: {range_km: 10, rcs_dbsm: -20, pd: 0.2}}"
    for change in ([f"radars=[{radar % (1, 15)}, {radar % (2, -18)}]"],
                   ["uav.rcs={base_rcs_dbsm: -20, peaks: [{azimuth_deg: 90, rcs_dbsm: 12, "
                    "width_deg: 2}]}"], ["solver.nodes_per_phase=11"]):
        other = _planned(change, cache)
        assert not any(s.reused for s in other.stages), change


def test_candidates_solved_in_worker_processes_give_the_serial_plan(tmp_path):
    from conftest import solved

    every = ["--set", "solver.schedule_candidates=3", "--set", "solver.candidate_search=all"]
    serial = solved(SMALL, tmp_path / "serial", *every, "--set", "solver.candidate_jobs=1")
    parallel = solved(SMALL, tmp_path / "parallel", *every, "--set", "solver.candidate_jobs=2")
    a, b = (json.loads((d / "summary.json").read_text()) for d in (serial, parallel))
    assert len(a["schedule"]["candidates"]) >= 2
    assert a["objective"]["value"] == b["objective"]["value"]
    assert [c["objective"] for c in a["schedule"]["candidates"]] == \
        [c["objective"] for c in b["schedule"]["candidates"]]
    ca_, cb = (read_columns(d / "trajectory.csv") for d in (serial, parallel))
    for column in ("time_s", "x_km", "y_km", "h_m", "pd_network"):
        assert np.array_equal(ca_[column], cb[column]), column


def test_a_failed_plan_names_the_radar_it_broke_most(tmp_path):
    # Flying east along y = 0 from x = 0 to 40 km, a radar 200 km off at (40, 200) km is
    # seen at an aspect of -(90 - atan(40/200)) = -78.7 deg at the start and -90 deg at the
    # end: 45 deg outside a nose sector of +-45 deg, while far too far for its Pd to count.
    from types import SimpleNamespace

    from radarplan.planning.stages.session import PlannerSession
    from radarplan.planning.stages.types import Sector

    data = yaml.safe_load((SCENARIOS / "paper_scenario1.yaml").read_text())
    data["radars"] = [{**data["radars"][0], "name": "Far", "x_km": 40.0, "y_km": 200.0}]
    path = tmp_path / "far.yaml"
    path.write_text(yaml.safe_dump(data))
    scenario = load_scenario(path)
    session = PlannerSession(scenario, build_world(scenario), scenario.objective.resolved())
    t = np.linspace(0.0, 200.0, 41)
    x = np.vstack([200.0 * t, 0 * t, 1000.0 + 0 * t, 200.0 + 0 * t, 0 * t, 0 * t])
    schedule = Schedule([PhasePlan(PhaseKind.STEALTH, 0, 200.0,
                                   sectors=(Sector(0, 0.0, math.radians(45.0)),))])
    failed = SimpleNamespace(phases=[SimpleNamespace(name="leg1_stealth1", x=x)])
    said = session.hardest_radar(schedule, failed)
    assert said.startswith("hardest radar Far: aspect 45.0 deg outside")
    assert "leg1_stealth1" in said


def test_a_pd_weight_lighter_than_another_terms_leads_with_every_term_at_the_heaviest():
    from radarplan.planning.stages.pipeline import lead_weights
    assert lead_weights({"time": 1.0, "stealth_pd": 0.0, "fuel": 0.0}) == \
        {"time": 1.0, "stealth_pd": 1.0, "fuel": 1.0}
    assert lead_weights({"time": 1.0, "stealth_pd": 0.5, "fuel": 2.0}) == \
        {"time": 2.0, "stealth_pd": 2.0, "fuel": 2.0}
    assert lead_weights({"time": 1.0, "stealth_pd": 1.0, "fuel": 1.0}) is None
    assert lead_weights({"time": 0.3, "stealth_pd": 1.0, "fuel": 0.0}) is None


def test_minimum_time_is_planned_on_the_lead_weights_then_flown_no_slower_than_their_plan(
        tmp_path):
    # small_crossing: a 60 km leg; at the top speed (232 m/s) it takes 258.6 s at least.
    own, out = _solve(tmp_path / "own", SMALL, "--objective", "min_time")
    lead, lead_out = _solve(tmp_path / "lead", SMALL)   # integrated: the lead weights
    assert own.exit_code == 0 and lead.exit_code == 0, own.output + lead.output
    s, s_lead = (json.loads((o / "summary.json").read_text()) for o in (out, lead_out))
    assert s["objective"]["weights"] == {"fuel": 0.0, "stealth_pd": 0.0, "time": 1.0}
    assert any("re-solved on the objective's own weights" in step for step in s["continuation"])
    t = read_columns(out / "trajectory.csv")["time_s"].astype(float)
    assert 60e3 / 232.0 <= t[-1] <= s_lead["flight"]["time_s"] * (1 + 1e-6)


def test_what_is_kept_back_of_the_budget_is_not_left_to_the_stages_before():
    from radarplan.planning.stages.session import PlannerSession
    s = load_scenario(SMALL)
    session = PlannerSession(s, build_world(s), s.objective.resolved())
    budget = s.solver.planning_budget_s
    assert session.remaining_s() == budget
    session.budget.reserve(0.25 * budget)
    assert session.remaining_s() == 0.75 * budget


def test_a_worker_spends_the_budget_as_it_stood_at_hand_out():
    import time

    from radarplan.planning.stages.processes import Handout, worker_session
    s = load_scenario(SMALL)
    budget = s.solver.planning_budget_s
    # Handed out 100 s into the run, 40 s kept back: however long the worker waited for a
    # free process, the counted budget left is the same. A share of 50 s at hand-out
    # leaves 50 s; a quarter of what is left, (budget - 100) / 4.
    weights = s.objective.resolved()
    session = worker_session(s, weights, Handout(100.0, 3600.0, reserved_s=40.0))
    time.sleep(0.2)
    assert session.remaining_s() == budget - 140.0
    shared = worker_session(s, weights, Handout(100.0, 3600.0, share_s=50.0))
    assert shared.remaining_s() == 50.0
    assert shared.budget_name() == "this corridor's share of the planning budget"
    quarter = worker_session(s, weights, Handout(100.0, 3600.0, fraction=0.25))
    assert quarter.remaining_s() == pytest.approx((budget - 100.0) / 4)
    # The parent's wall-clock net, spent: nothing is left, and the budget says why.
    late = worker_session(s, weights, Handout(100.0, 0.0))
    assert late.remaining_s() == 0.0 and "wall-clock net" in late.budget_name()


def _fraction_and_value(handout, value):
    return handout.fraction, value


def test_corridors_in_workers_each_get_an_even_part_whatever_the_number_of_workers():
    from radarplan.planning.stages.processes import in_order
    from radarplan.planning.stages.session import PlannerSession
    s = load_scenario(SMALL)
    session = PlannerSession(s, build_world(s), s.objective.resolved())
    # 3 corridors get a third each of what is left at hand-out, on 2 workers as on 1:
    # the plans must not depend on how many cores the machine has.
    for jobs in (1, 2):
        out = list(in_order(session, _fraction_and_value, jobs, [("a",), ("b",), ("c",)],
                            "corridor", shared_out=True))
        assert out == [(pytest.approx(1 / 3), "a"), (pytest.approx(1 / 3), "b"),
                       (pytest.approx(1 / 3), "c")]


def test_each_solve_of_a_batch_gets_its_share_of_the_cores_and_a_side_worker_holds_one(
        monkeypatch):
    import os

    from radarplan.common.cores import CORES_VAR, environment_for
    from radarplan.planning.stages.processes import workers
    monkeypatch.setenv(CORES_VAR, "4")
    # Two solves side by side on 4 cores get 2 each; more solves than cores, 1 each.
    assert [environment_for(j)[CORES_VAR] for j in (1, 2, 3, 8)] == ["4", "2", "1", "1"]
    # "0" is one worker per core; one core already planning the legs leaves 3.
    assert (workers(0), workers(0, busy=1), workers(3, busy=3)) == (4, 3, 3)
    monkeypatch.setenv(CORES_VAR, "1")
    assert workers(0, busy=1) == 1
    monkeypatch.setenv(CORES_VAR, "many")
    assert workers(0) == max(1, os.cpu_count() or 1)


def _echo(handout, value):
    return value


def test_a_side_worker_holds_a_core_until_it_is_collected():
    from radarplan.planning.stages.processes import Background
    from radarplan.planning.stages.session import PlannerSession
    s = load_scenario(SMALL)
    session = PlannerSession(s, build_world(s), s.objective.resolved())
    side = Background(session, _echo, ("legs",))
    assert session.side_workers == 1
    assert side.result(session, "the echo") == "legs"
    side.close()
    assert session.side_workers == 0


def _speaks(handout, scenario):
    from radarplan.planning.stages.processes import worker_session
    from radarplan.planning.stages.records import StageRecord
    session = worker_session(scenario, scenario.objective.resolved(), handout)
    session.reporter.stage("mend round 1")
    session.reporter.iteration({"iteration": 7, "objective": 2.5, "infeasibility": 0.1,
                                "stage": "mend round 1"})
    session.record(StageRecord("mend round 1", 3.0, iterations=7))
    return handout.tag


class _Heard:
    def __init__(self):
        self.notes, self.iterations, self.done = [], [], []

    def stage(self, name):
        self.notes.append(name)

    def note(self, text):
        self.notes.append(text)

    def iteration(self, info):
        self.iterations.append(info)

    def finished(self, record):
        self.done.append(record.name)

    def stopped(self):
        return False


def test_what_workers_do_is_shown_by_the_parent_as_they_do_it_named_by_their_work():
    from radarplan.planning.stages.processes import in_order
    from radarplan.planning.stages.session import PlannerSession
    s = load_scenario(SMALL)
    heard = _Heard()
    session = PlannerSession(s, build_world(s), s.objective.resolved(), heard)
    out = list(in_order(session, _speaks, 2, [(s,), (s,)], "candidate",
                        names=["candidate 1", "corridor 3"]))
    assert out == ["candidate 1", "corridor 3"]
    assert {"candidate 1: mend round 1", "corridor 3: mend round 1"} <= set(heard.notes)
    assert sorted(heard.done) == ["candidate 1: mend round 1", "corridor 3: mend round 1"]
    # The first iteration of each is always sent (none before it to rate-limit against).
    assert sorted(i["where"] for i in heard.iterations) == \
        ["candidate 1: mend round 1", "corridor 3: mend round 1"]
    assert all(i["iteration"] == 7 for i in heard.iterations)


def test_a_leg_hands_on_the_time_since_its_last_detection_and_refuses_to_end_in_one():
    from types import SimpleNamespace

    from radarplan.planning.stages.legs import lead_in_after
    scenario = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    t_loss, p_low = scenario.game.t_loss_s, scenario.game.p_low
    t = np.arange(0.0, 80.0 + 0.5 * t_loss + 1e-9, 0.1)
    seen = np.where((t >= 50.0) & (t <= 80.0), 0.9, 0.5 * p_low)

    def after(pd, times=t):
        return lead_in_after(scenario, SimpleNamespace(track=SimpleNamespace(
            t=times, pd_network=pd)))
    # Detected until 80 s, the leg ends t_loss/2 later: the next leg owes the other half.
    assert after(seen) == pytest.approx(0.5 * t_loss, abs=0.2)
    assert after(np.full_like(t, 0.5 * p_low)) == 0.0
    assert after(np.where(t >= 50.0, 0.9, 0.0)) is None
    later = np.arange(0.0, 80.0 + 2.0 * t_loss, 0.1)
    assert after(np.where((later >= 50.0) & (later <= 80.0), 0.9, 0.0), later) == 0.0


def test_a_leg_alone_starts_where_the_last_ended_with_its_limits_moved_on():
    from radarplan.planning.stages.legs import leg_scenario, start_at
    base = load_scenario(SCENARIOS / "paper_scenario2.yaml")
    route = base.route.model_copy(update={"max_duration_s": 9000.0, "waypoints": [
        base.route.waypoints[0].model_copy(update={"arrival_max_s": 3000.0}),
        *base.route.waypoints[1:]]})
    scenario = base.model_copy(update={"route": route})
    x = np.array([248e3, 272e3, 5000.0, 200.0, 2.5 * math.pi, 0.01])
    start = start_at(scenario, "T1", x)
    assert start.heading_deg == pytest.approx(90.0) and start.speed_mps == 200.0
    leg = leg_scenario(scenario, 0, scenario.route.start, 0.0, 60.0)
    assert leg.route.end.name == "T1" and leg.route.end.arrival_max_s == 3000.0
    assert leg.solver.planning_budget_s == 60.0
    second = leg_scenario(scenario, 1, start, 1200.0, 60.0)
    assert (second.route.start.x_km, second.route.start.y_km) == (248.0, 272.0)
    assert second.route.end.name == "T2" and second.route.waypoints == []
    assert second.route.max_duration_s == 9000.0 - 1200.0
    assert len(second.route.points()) == 2


def test_the_scenario_chooses_the_collocation_and_every_plan_is_verified():
    # The transcription is the one asked for. Radau's plans chatter in their controls on
    # this problem (docs/scenario.md): the verifier, not the solver's word, decides.
    from radarplan.planning.stages.pipeline import plan

    for method, must_win in (("lg", True), ("lgr", False)):
        s = load_scenario(SMALL, [f"solver.method={method}"])
        planned = plan(s, build_world(s))
        assert planned.result.transcription.method == method
        assert planned.verdict.won or (not must_win and planned.verdict.reasons)
