"""The scenario schema and its bad-input reporting."""

import re
import subprocess
import sys

import pytest
import yaml
from conftest import SCENARIOS
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.inputs.loader import ScenarioError, load_scenario
from radarplan.physics.world import build_world, pd_half_ranges_km

LINE = re.compile(r"^(?P<file>[^:\n]+):(?P<line>\d+):(?P<col>\d+): (?P<field>[^:\n]+): (?P<msg>.+)$")
FILE_LINE = re.compile(r"^[^:\n]+: .+$")

runner = CliRunner()


def test_bundled_scenarios_validate():
    for name in ("paper_scenario1.yaml", "paper_scenario2.yaml"):
        s = load_scenario(SCENARIOS / name)
        assert s.game.t_exposure_s == 15.0


def test_scenario2_ranges_follow_table2():
    # Table 2, 0 dBsm column: 268 / 225 / 120 / 120 / 52 / 52 km at the reference Pd.
    s = load_scenario(SCENARIOS / "paper_scenario2.yaml")
    world = build_world(s)
    ref = [r.range_for_pd(0.2, 1.0) / 1e3 for r in world.radars]
    assert ref == pytest.approx([268, 225, 120, 120, 52, 52])
    # The Pd = 0.5 range scales with the fourth root of RCS: -10 dB is x 10**-0.25.
    half = pd_half_ranges_km(world, 0)
    assert half[1] / half[2] == pytest.approx(10 ** -0.25)


def test_validate_command_prints_ranges_and_legs():
    result = runner.invoke(app, ["validate", str(SCENARIOS / "paper_scenario2.yaml")])
    assert result.exit_code == 0, result.output
    assert "320.2" in result.output  # T2 -> base: hypot(12, 320) km
    assert "scenario is valid" in result.output


def test_version_and_help():
    assert runner.invoke(app, ["--version"]).output.startswith("radarplan ")
    for cmd in ([], ["validate"]):
        assert runner.invoke(app, [*cmd, "--help"]).exit_code == 0


def _write(tmp_path, text, name="s.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _replace(text, old, new, count=1):
    assert old in text, old
    return text.replace(old, new, count)


def _one_error(path):
    result = runner.invoke(app, ["validate", str(path)])
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert len(lines) == 1, lines
    return lines[0]


BAD_EDITS = {
    "pd_above_one": (("detection: {range_km: 35.82, rcs_dbsm: -20, pd: 0.2}\n    pfa: 1.0e-6\n"
                      "\nroute", "detection: {range_km: 35.82, rcs_dbsm: -20, pd: 1.5}\n"
                      "    pfa: 1.0e-6\n\nroute"), "radars[1].detection.pd", "between 0 and 1"),
    "typo_key": (("  - name: R2\n    band: X\n    x_km: 0", "  - name: R2\n    band: X\n    x_kn: 0"),
                 "radars[1].x_kn", "did you mean 'x_km'"),
    "missing_end": (("  end:\n    name: B\n    x_km: 90\n    y_km: 0\n", ""),
                    "route.end", "required field is missing"),
    "duplicate_radar": (("  - name: R2", "  - name: R1"), "radars[1].name", "duplicate radar name"),
    "speed_bounds_reversed": (("speed_min_mps: 165", "speed_min_mps: 240"),
                              "uav.speed_min_mps", "must be below speed_max_mps"),
    "same_point": (("    name: B\n    x_km: 90\n    y_km: 0", "    name: B\n    x_km: -90\n    y_km: 0"),
                   "route.end.x_km", "same place"),
    "point_on_radar": (("    name: B\n    x_km: 90\n    y_km: 0", "    name: B\n    x_km: 0\n    y_km: 40"),
                       "route.end.x_km", "site of radar 'R1'"),
    "not_a_number": (("y_km: 40", "y_km: forty"), "radars[0].y_km", "must be a number"),
    "p_low_above_high": (("p_low: 0.2\n  p_high: 1.0", "p_low: 0.9\n  p_high: 0.5"),
                         "game.p_low", "below p_high"),
    "duplicate_yaml_key": (("  t_loss_s: 60", "  t_loss_s: 60\n  t_loss_s: 70"),
                           "game.t_loss_s", "key given twice"),
    "nan_value": (("t_loss_s: 60", "t_loss_s: .nan"), "game.t_loss_s", "finite"),
    "preset_and_weights": (("preset: integrated", "preset: integrated\n  weights: {time: 1}"),
                           "objective.preset", "not both"),
    "unknown_rcs_model": (("model: peaks", "model: sphere"), "uav.rcs", "peaks"),
    "start_speed_out_of_bounds": (("altitude_m: 1000   #", "speed_mps: 300\n    altitude_m: 1000   #"),
                                  "route.start.speed_mps", "speed bounds"),
    "negative_width": (("width_deg: 2}\n      - {azimuth_deg: 180",
                        "width_deg: -2}\n      - {azimuth_deg: 180"),
                       "uav.rcs.peaks[0].width_deg", "greater than 0"),
    "bad_preset": (("preset: integrated", "preset: fastest"), "objective.preset", "integrated"),
    # -4000 dBsm underflows to 0 m^2 and would divide by zero in the radar equation.
    "rcs_underflows": (("base_rcs_dbsm: -20", "base_rcs_dbsm: -4000"), "uav.rcs.base_rcs_dbsm",
                       "greater than or equal to -100"),
    "nodes_not_int": (("nodes_per_phase: 12", "nodes_per_phase: 12.5"),
                      "solver.nodes_per_phase", "whole number"),
}


@pytest.mark.parametrize("case", sorted(BAD_EDITS))
def test_bad_scenario_gives_one_located_line(tmp_path, scenario1_text, case):
    (old, new), field, fragment = BAD_EDITS[case]
    text = _replace(scenario1_text, old, new)
    path = _write(tmp_path, text)
    m = LINE.match(_one_error(path))
    assert m, _one_error(path)
    assert m["field"] == field and fragment in m["msg"]
    assert m["file"] == str(path)
    line = int(m["line"])
    assert 1 <= line <= text.count("\n") + 1


def test_located_line_points_at_the_value(tmp_path, scenario1_text):
    text = _replace(scenario1_text, "y_km: -40", "y_km: [1, 2]")
    path = _write(tmp_path, text)
    m = LINE.match(_one_error(path))
    lineno = text.splitlines().index("    y_km: [1, 2]") + 1
    assert int(m["line"]) == lineno and int(m["col"]) == len("    y_km: ") + 1


@pytest.mark.parametrize("content, fragment", [
    (None, "no such file"), ("", "file is empty"), ("- a\n- b\n", "must be a mapping"),
    ("name: x\nroute: {start: [1,\n", "YAML syntax error"), (b"\xff\xfe\x00", "not a UTF-8")])
def test_unreadable_files(tmp_path, content, fragment):
    path = tmp_path / "s.yaml"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    line = _one_error(path)
    assert line.startswith(str(path)) and fragment in line


def test_directory_is_rejected(tmp_path):
    assert "is a directory" in _one_error(tmp_path)


def test_exit_code_and_stderr_from_a_real_process(tmp_path):
    path = _write(tmp_path, "name: x\n")
    proc = subprocess.run([sys.executable, "-m", "radarplan", "validate", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stdout == "" and "Traceback" not in proc.stderr
    assert LINE.match(proc.stderr.strip()) and "route" in proc.stderr


TABLE_SCENARIO = """\
name: table-rcs
route:
  start: {x_km: 0, y_km: 0, altitude_m: 1000}
  end: {x_km: 50, y_km: 0}
uav:
  rcs:
    model: table
    file: rcs.csv
"""


@pytest.mark.parametrize("csv_text, fragment", [
    (None, "not found"),
    ("azimuth_deg,rcs_dbsm\n0,-20\n180,-10\n90,-15\n360,-20\n", "must increase"),
    ("azimuth_deg,rcs_dbsm\n0,-20\n90,abc\n180,-10\n360,-20\n", "not a number"),
    ("azimuth_deg,rcs_dbsm\n0,-20\n90,-15\n180,-10\n270,-20\n", "from 0 to 360"),
    ("azimuth_deg,rcs_dbsm\n0,-20\n90,-15\n180,-10\n360,-21\n", "periodic"),
    ("az,rcs\n0,-20\n90,-15\n180,-10\n360,-20\n", "header"),
])
def test_bad_rcs_tables(tmp_path, csv_text, fragment):
    path = _write(tmp_path, TABLE_SCENARIO)
    if csv_text is not None:
        (tmp_path / "rcs.csv").write_text(csv_text)
    m = LINE.match(_one_error(path))
    assert m and m["field"] == "uav.rcs.file" and fragment in m["msg"]
    assert int(m["line"]) == 8


def test_good_rcs_table_builds(tmp_path):
    path = _write(tmp_path, TABLE_SCENARIO)
    (tmp_path / "rcs.csv").write_text(
        "azimuth_deg,rcs_dbsm\n0,-25\n90,-15\n180,-10\n270,-15\n360,-25\n")
    world = build_world(load_scenario(path))
    assert world.rcs.dbsm_at([0.0, 90.0, 180.0]) == pytest.approx([-25, -15, -10], abs=1e-9)


def test_problem_list_collects_every_cross_field_error(tmp_path, scenario1_text):
    text = _replace(scenario1_text, "speed_min_mps: 165", "speed_min_mps: 240")
    text = _replace(text, "  - name: R2", "  - name: R1")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_write(tmp_path, text))
    assert len(exc.value.problems) == 2


def test_loaded_yaml_round_trips_through_the_schema(scenario1_text):
    data = yaml.safe_load(scenario1_text)
    from radarplan.inputs.scenario import Scenario
    s = Scenario.model_validate(data)
    again = Scenario.model_validate(s.model_dump())
    assert again == s


def test_readme_example_scenario_validates(tmp_path):
    from conftest import ROOT
    text = (ROOT / "README.md").read_text()
    block = text.split("```yaml\n", 1)[1].split("```", 1)[0]
    assert len(block.strip().splitlines()) <= 10
    path = tmp_path / "readme.yaml"
    path.write_text(block)
    s = load_scenario(path)
    assert [r.name for r in s.radars] == ["R1", "R2"] and s.game.t_exposure_s == 15.0
