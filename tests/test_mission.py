"""Pop-up threats: `radarplan simulate` flies the mission and re-plans in flight."""

import json
import math

import numpy as np
import pytest
import yaml
from conftest import ROOT, SCENARIOS, read_columns, solved
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.physics.models.rcs import Peak, PeaksRcs

SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"
POPUP = SCENARIOS / "popup_threat.yaml"
PFA = 1e-6


def _simulate(scenario, out, *args, plots=False):
    r = CliRunner().invoke(app, ["simulate", str(scenario), "-o", str(out),
                                 *([] if plots else ["--no-plots"]), *args])
    return r, out


def _pd(c, site, range_m, peaks, shape="gaussian", meaning="fwhm"):
    """A radar's Pd along a trajectory.csv, from textbook formulas: Swerling I, the radar
    equation, the azimuth from numpy atan2."""
    x, y, h = (c["x_km"].astype(float) * 1e3, c["y_km"].astype(float) * 1e3,
               c["h_m"].astype(float))
    heading = np.radians(c["heading_deg"].astype(float))
    azimuth = np.degrees(heading - np.arctan2(site[1] - y, site[0] - x)) % 360.0
    sigma = 10 ** (PeaksRcs(-20.0, peaks, shape, meaning).dbsm_at(azimuth) / 10)
    snr0 = math.log(PFA) / math.log(0.2) - 1
    r2 = (x - site[0]) ** 2 + (y - site[1]) ** 2 + h**2
    return np.exp(math.log(PFA) / (1 + snr0 * (range_m**2 / r2) ** 2 * sigma / 0.01))


def _tracks(t, pd, p_low=0.2, t_loss=60.0):
    """Detections (Pd above p_low), merged where a radar has not lost the aircraft."""
    above = pd > p_low
    edges = np.flatnonzero(np.diff(np.concatenate([[0], above.astype(int), [0]])))
    tracks = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        a_t, b_t = t[max(a - 1, 0)], t[min(b, t.size - 1)]
        if tracks and a_t - tracks[-1][1] < t_loss:
            tracks[-1][1] = b_t
        else:
            tracks.append([a_t, b_t])
    return tracks


PAPER_PEAKS = (Peak(60, 13.01, 2), Peak(180, 10, 2), Peak(300, 13.01, 2))


def _popup_network(c, threat_from_s):
    t = c["time_s"].astype(float)
    r1 = _pd(c, (0.0, 40e3), 35.82e3, PAPER_PEAKS)
    r2 = _pd(c, (0.0, -40e3), 35.82e3, PAPER_PEAKS)
    t1 = np.where(t >= threat_from_s, _pd(c, (40e3, 0.0), 12e3, PAPER_PEAKS), 0.0)
    return t, 1 - (1 - r1) * (1 - r2) * (1 - t1), t1


@pytest.fixture(scope="module")
def popup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("popup")
    original = solved(POPUP, tmp / "original")   # solve ignores threats: the take-off plan
    # A deadline no shared machine misses: what is checked is the flight, not the clock
    # (benchmarks/popup.py measures the latency).
    data = yaml.safe_load(POPUP.read_text())
    data["replan"] = {"deadline_s": 10.0}
    scenario = tmp / "popup.yaml"
    scenario.write_text(yaml.safe_dump(data))
    result, flown = _simulate(scenario, tmp / "flown", plots=True)
    return original, result, flown


def test_the_plan_flown_unchanged_loses_to_the_pop_up_threat(popup):
    original, _, _ = popup
    c = read_columns(original / "trajectory.csv")
    assert "pd_T1" not in c
    t, net, t1 = _popup_network(c, 550.0)
    assert t1.max() > 0.9   # the take-off plan flies over the threat's site
    assert max(b - a for a, b in _tracks(t, net)) > 15.0


def test_the_simulated_mission_re_plans_and_wins_rederived_from_its_csv(popup):
    _, result, flown = popup
    assert result.exit_code == 0, result.output
    c = read_columns(flown / "trajectory.csv")
    t, net, t1 = _popup_network(c, 550.0)
    assert net == pytest.approx(c["pd_network"].astype(float), abs=1e-4)
    assert np.all(c["pd_T1"].astype(float)[t < 550.0] == 0.0)
    assert max(b - a for a, b in _tracks(t, net)) <= 15.0 + 0.2
    assert math.hypot(c["x_km"][-1] - 90.0, c["y_km"][-1]) < 0.5
    replans = read_columns(flown / "replans.csv")
    # The threat, 40 km from the aircraft when it appears, would not see the take-off plan
    # for a minute: that plan is flown on (verified so) while the rest is re-planned.
    assert list(replans["event"]) == ["T1 (plan kept)", "T1 (rest of the route)"]
    assert list(replans["adopted"]) == ["true", "true"]
    assert list(replans["verdict"]) == ["held", "won"]
    kept_from, rest_from = replans["from_s"].astype(float)
    assert kept_from == pytest.approx(550.0 + 10.0)
    assert kept_from + 10.0 <= rest_from <= kept_from + 30.0   # half the 60 s horizon
    # ... at least 10 s before the threat would have seen it (from the take-off plan's CSV).
    t_o, _, t1_o = _popup_network(read_columns(popup[0] / "trajectory.csv"), 550.0)
    assert rest_from <= t_o[(t_o >= kept_from) & (t1_o > 0.2)][0] - 10.0 + 0.1
    summary = json.loads((flown / "summary.json").read_text())
    assert summary["verdict"]["verdict"] == "won" and (flown / "mission.png").stat().st_size
    assert [p["from_s"] for p in summary["mission"]["plans_flown"]] == pytest.approx(
        [0.0, rest_from])
    assert [p["kind"] for p in summary["mission"]["plans_flown"]] == ["plan", "plan"]
    # The flight is continuous where the re-plan takes over.
    k = int(np.searchsorted(t, rest_from))
    step = np.hypot(np.diff(c["x_km"][k - 2:k + 2]), np.diff(c["y_km"][k - 2:k + 2])) * 1e3
    assert step.max() < 0.1 * 232 * 1.2


def _small_with(tmp_path, threat: dict, **replan) -> str:
    data = yaml.safe_load(SMALL.read_text())
    data["threats"] = [{"name": "T", "detection": {"range_km": 5, "rcs_dbsm": -20,
                                                   "pd": 0.2}, **threat}]
    if replan:
        data["replan"] = replan
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_whole_rest_re_plan_due_during_an_exposure_waits_for_it(tmp_path):
    plain = solved(SMALL, tmp_path / "plain")
    (a, b), *_ = json.loads((plain / "summary.json").read_text())["verdict"]["exposures"]
    # A far threat (nothing to avoid), learnt of during the plan's exposure.
    path = _small_with(tmp_path, {"x_km": 0, "y_km": -60, "appears_at_s": a + 1.0 - 5.0},
                       horizon_s=0.0, deadline_s=5.0)
    result, flown = _simulate(path, tmp_path / "flown")
    assert result.exit_code == 0, result.output
    replans = read_columns(flown / "replans.csv")
    assert replans["from_s"][0] >= b and "waited for the detection" in replans["note"][0]
    c = read_columns(flown / "trajectory.csv")
    t = c["time_s"].astype(float)
    net = 1 - (1 - _pd(c, (0.0, 15e3), 10e3, PAPER_PEAKS)) * \
        (1 - np.where(t >= a - 4.0, _pd(c, (0.0, -60e3), 5e3, PAPER_PEAKS), 0.0))
    assert net == pytest.approx(c["pd_network"].astype(float), abs=1e-4)
    assert max(b - a for a, b in _tracks(t, net)) <= 15.0 + 0.2


def test_a_threat_known_at_take_off_plans_as_a_radar(tmp_path):
    threat = {"x_km": 10, "y_km": -20, "appears_at_s": 0}
    result, flown = _simulate(_small_with(tmp_path, threat), tmp_path / "flown")
    assert result.exit_code == 0, result.output
    data = yaml.safe_load(SMALL.read_text())
    data["radars"].append({"name": "T", "x_km": 10, "y_km": -20,
                           "detection": {"range_km": 5, "rcs_dbsm": -20, "pd": 0.2}})
    as_radar = tmp_path / "as_radar.yaml"
    as_radar.write_text(yaml.safe_dump(data))
    planned = solved(as_radar, tmp_path / "planned")
    a, b = (read_columns(d / "trajectory.csv") for d in (flown, planned))
    for column in ("time_s", "x_km", "y_km", "h_m", "pd_network", "pd_T"):
        assert np.array_equal(a[column], b[column]), column
    assert (flown / "replans.csv").read_text().strip().count("\n") == 0   # the header alone


def test_a_threat_after_the_mission_ends_is_a_warning(tmp_path):
    path = _small_with(tmp_path, {"x_km": 0, "y_km": -20, "appears_at_s": 1e5})
    result, _ = _simulate(path, tmp_path / "flown")
    assert result.exit_code == 0, result.output
    assert "warning: threat 'T' appears at 100000 s, after the mission ends" in result.output


@pytest.mark.parametrize("threat,where,message", [
    ({"x_km": 0, "y_km": 5, "appears_at_s": 100, "disappears_at_s": 50},
     "threats[0].disappears_at_s", "must come after appears_at_s 100 s"),
    ({"x_km": 0, "y_km": 5}, "threats[0].appears_at_s", "required"),
    ({"x_km": 0, "y_km": 5, "appears_at_s": -1}, "threats[0].appears_at_s", ""),
    ({"name": "R1", "x_km": 0, "y_km": 5, "appears_at_s": 1}, "threats[0].name",
     "duplicate radar name 'R1' (also radars[0])"),
])
def test_bad_threat_input_gets_a_located_one_line_error(tmp_path, threat, where, message):
    data = yaml.safe_load(SMALL.read_text())
    data["threats"] = [{"name": "T", "detection": {"range_km": 5, "rcs_dbsm": -20, "pd": 0.2},
                        **threat}]
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    result, out = _simulate(path, tmp_path / "out")
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.output
    assert lines[0].startswith(f"{path}:") and where in lines[0] and message in lines[0]
    assert not out.exists()


def test_a_horizon_too_short_to_hold_a_sweep_is_a_located_error(tmp_path):
    path = _small_with(tmp_path, {"x_km": 0, "y_km": 5, "appears_at_s": 10}, horizon_s=12)
    result, out = _simulate(path, tmp_path / "out")
    assert result.exit_code == 2 and len(result.output.strip().splitlines()) == 1
    assert "replan.horizon_s" in result.output and "at least 30 s (got 12)" in result.output
    assert not out.exists()


def test_a_threat_that_sees_the_aircraft_as_it_appears_loses_its_track_in_time(tmp_path):
    # The threat switches on 4.5 km abeam of the aircraft, inside its 5 km range: it
    # detects at once (and still does when the manoeuvre starts, 10 s later), and the
    # manoeuvre's lead must end that track within t_exposure (40 s here).
    data = yaml.safe_load(SMALL.read_text())
    data["game"] = {"t_search_s": 20, "t_resp_s": 20}
    path = tmp_path / "base.yaml"
    path.write_text(yaml.safe_dump(data))
    c = read_columns(solved(path, tmp_path / "plain") / "trajectory.csv")
    t = c["time_s"].astype(float)
    due = 40.0
    k = int(np.searchsorted(t, due - 10.0))
    left = np.radians(c["heading_deg"][k]) + math.pi / 2
    site = (c["x_km"][k] * 1e3 + 4.5e3 * math.cos(left), c["y_km"][k] * 1e3 + 4.5e3 *
            math.sin(left))
    data["threats"] = [{"name": "T", "x_km": float(site[0] / 1e3), "y_km": float(site[1] / 1e3),
                        "appears_at_s": due - 10.0, "antenna_height_m": 0,
                        "detection": {"range_km": 5, "rcs_dbsm": -20, "pd": 0.2}}]
    data["replan"] = {"deadline_s": 10.0}
    path.write_text(yaml.safe_dump(data))
    result, flown = _simulate(path, tmp_path / "flown")
    replans = read_columns(flown / "replans.csv")
    assert replans["event"][0] == "T (horizon)" and replans["adopted"][0] == "true", \
        replans["note"]
    c = read_columns(flown / "trajectory.csv")
    t = c["time_s"].astype(float)
    threat = np.where(t >= due - 10.0, _pd(c, site, 5e3, PAPER_PEAKS), 0.0)
    net = 1 - (1 - _pd(c, (0.0, 15e3), 10e3, PAPER_PEAKS)) * (1 - threat)
    assert net == pytest.approx(c["pd_network"].astype(float), abs=1e-4)
    first = _tracks(t, threat)[0]
    assert first[0] == pytest.approx(due - 10.0, abs=0.15)   # seen from when it radiates
    assert first[1] > due                                     # and still when re-planned
    assert max(b - a for a, b in _tracks(t, net)) <= 40.0 + 0.2
    assert result.exit_code == 0, result.output


def test_replan_re_plans_a_stored_result_from_its_state_at_t(tmp_path):
    stored = solved(SMALL, tmp_path / "stored")
    threat = "{name: T, x_km: 15, y_km: 0, detection: {range_km: 4, rcs_dbsm: -20, pd: 0.2}}"
    r = CliRunner().invoke(app, ["replan", str(stored), "--at-s", "40", "--threat", threat,
                                 "-o", str(tmp_path / "again"), "--no-plots"])
    assert r.exit_code == 0, r.output
    before, after = (read_columns(d / "trajectory.csv") for d in (stored, tmp_path / "again"))
    replans = read_columns(tmp_path / "again" / "replans.csv")
    assert list(replans["adopted"]) == ["true"] and replans["from_s"][0] == 40.0
    early = before["time_s"] < 40.0 - 1e-9
    n = int(early.sum())
    for column in ("x_km", "y_km", "h_m"):
        assert np.array_equal(after[column][:n], before[column][:n]), column
    assert np.all(after["pd_T"][:n] == 0.0) and after["pd_T"][n:].max() > 0.0
    # The stored plan, flown on, would be tracked by the threat too long; the flight
    # re-planned at 40 s is not (network Pd recomputed here, the threat from 40 s on).
    def network(c):
        t = c["time_s"].astype(float)
        return t, 1 - (1 - _pd(c, (0.0, 15e3), 10e3, PAPER_PEAKS)) * (
            1 - np.where(t >= 40.0, _pd(c, (15e3, 0.0), 4e3, PAPER_PEAKS), 0.0))
    t, net = network(after)
    assert net == pytest.approx(after["pd_network"].astype(float), abs=5e-3)
    assert max(b - a for a, b in _tracks(t, net)) <= 15.0 + 0.2
    assert max(b - a for a, b in _tracks(*network(before))) > 15.0


@pytest.mark.parametrize("args,message", [
    (["--at-s", "100", "--threat", "{name: T, x_km: 15"], "--threat 1: YAML syntax error"),
    (["--at-s", "1e6", "--threat", "{name: T, x_km: 1, y_km: 1, detection: {range_km: 4, "
                                   "rcs_dbsm: -20, pd: 0.2}}"], "--at-s: 1e+06 s is not within"),
    (["--at-s", "100", "--threat", "{name: T, x_km: 1, y_km: 1}"], "--threat 1: detection:"),
    (["--at-s", "100", "--threat", "{name: R1, x_km: 1, y_km: 1, detection: {range_km: 4, "
                                   "rcs_dbsm: -20, pd: 0.2}}"], "duplicate radar name 'R1'"),
    (["--at-s", "100", "--threat", "{name: T, x_km: 1, y_km: 1, pfa: 0.5, detection: "
                                   "{range_km: 4, rcs_dbsm: -20, pd: 0.2}}"],
     "--threat 1: detection.pd: must exceed the radar's pfa 0.5"),
])
def test_replan_bad_input_gets_one_line(tmp_path, args, message):
    stored = solved(SMALL, tmp_path / "stored")
    r = CliRunner().invoke(app, ["replan", str(stored), *args, "-o", str(tmp_path / "o")])
    assert r.exit_code == 2, r.output
    assert len(r.output.strip().splitlines()) == 1 and message in r.output
    assert not (tmp_path / "o").exists()


def test_with_no_re_plan_in_time_the_fallback_turn_is_flown_and_the_rest_re_planned(tmp_path):
    # A threat on the path, a deadline no re-plan can meet: the plan flown on would lose,
    # so the aircraft turns away, levels, and the rest is re-planned from the turn's end.
    path = _small_with(tmp_path, {"x_km": 12, "y_km": 0, "appears_at_s": 60.0,
                                  "detection": {"range_km": 6, "rcs_dbsm": -20, "pd": 0.2}},
                       horizon_s=0.0, deadline_s=0.001, fallback_s=40.0)
    result, flown = _simulate(path, tmp_path / "flown")
    replans = read_columns(flown / "replans.csv")
    assert "fallback turn flown for 40 s" in replans["note"][0]
    assert replans["event"][1] == "T (after the fallback turn)"
    assert replans["from_s"][1] == pytest.approx(replans["from_s"][0] + 40.0)
    c = read_columns(flown / "trajectory.csv")
    t = c["time_s"].astype(float)
    turn = (t > replans["from_s"][0] + 10.0) & (t < replans["from_s"][1])
    heading = np.unwrap(np.radians(c["heading_deg"].astype(float)[turn]))
    assert np.ptp(heading) < 1e-3                                # straight after the turn
    assert np.ptp(c["h_m"].astype(float)[turn]) < 20.0           # and level
    net = 1 - (1 - _pd(c, (0.0, 15e3), 10e3, PAPER_PEAKS)) * (
        1 - np.where(t >= 60.0, _pd(c, (12e3, 0.0), 6e3, PAPER_PEAKS), 0.0))
    during = (t >= replans["from_s"][0]) & (t < replans["from_s"][1])
    assert net[during].max() < 0.2                               # and unseen
    assert result.exit_code in (0, 3), result.output


def test_no_fallback_while_the_current_plan_still_wins(tmp_path):
    path = _small_with(tmp_path, {"x_km": 0, "y_km": -80, "appears_at_s": 60.0},
                       horizon_s=0.0, deadline_s=0.001, fallback_s=40.0)
    result, flown = _simulate(path, tmp_path / "flown")
    assert result.exit_code == 0, result.output
    replans = read_columns(flown / "replans.csv")
    assert "the current plan still wins: flown on" in replans["note"][0]
    assert replans["adopted"][0] == "false" and len(replans["event"]) == 1


@pytest.mark.parametrize("span_s", [1200.0, pytest.param(3600.0, marks=pytest.mark.slow)])
def test_a_long_fallback_holds_speed_and_altitude_inside_the_envelope(tmp_path, span_s):
    # A fallback of 20 min or an hour: the turn's flight is held level at its speed, so
    # the flown mission never leaves the aircraft's limits (checked from the CSV, against
    # the scenario's own uav bounds).
    path = _small_with(tmp_path, {"x_km": 12, "y_km": 0, "appears_at_s": 60.0,
                                  "detection": {"range_km": 6, "rcs_dbsm": -20, "pd": 0.2}},
                       horizon_s=0.0, deadline_s=0.001, fallback_s=span_s)
    result, flown = _simulate(path, tmp_path / "flown")
    assert result.exit_code in (0, 3), result.output
    uav = yaml.safe_load(SMALL.read_text()).get("uav", {})
    c = read_columns(flown / "trajectory.csv")
    v, h = c["v_mps"].astype(float), c["h_m"].astype(float)
    v_max, h_min = uav.get("speed_max_mps", 232.0), uav.get("altitude_min_m", 100.0)
    assert v.max() <= v_max * 1.005 and h.min() >= h_min * 0.995, (v.max(), h.min())


def test_a_fallback_that_would_leave_the_envelope_is_not_flown(tmp_path):
    # The same fallback on an aircraft whose speed floor lies above the speed it flies
    # at: no hold can keep it inside, so the turn is refused and says why.
    from radarplan.app.simulate import Flown, fallback
    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.planning.stages.pipeline import plan

    s = load_scenario(SMALL)
    world = build_world(s)
    current = Flown(plan(s, world), 0.0, 0)
    threat = load_scenario(_small_with(tmp_path, {"x_km": 12, "y_km": 0,
                                                  "appears_at_s": 60.0})).threats[0]
    assert fallback(s, world, current, 60.0, threat) is not None
    v60 = float(np.interp(60.0, current.plan.track.t, current.plan.track.x[3]))
    tight = s.model_copy(update={"uav": s.uav.model_copy(update={
        "speed_min_mps": v60 + 5.0, "speed_max_mps": v60 + 6.0})})
    assert fallback(tight, world, current, 60.0, threat) is None
