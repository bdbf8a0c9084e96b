"""Commands under misuse and signals: one-line errors, no traceback, no orphaned solves."""

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time

import pytest
from conftest import ROOT, SCENARIOS, solved
from typer.testing import CliRunner

from radarplan.app.cli import app

runner = CliRunner()
SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"


@pytest.fixture(scope="module")
def result_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cmd") / "out"
    return solved(SMALL, out)


def _copy(result_dir, tmp_path):
    dest = tmp_path / "copy"
    shutil.copytree(result_dir, dest)
    return dest


def _one_line_error(result, fragment):
    lines = [ln for ln in result.output.splitlines() if ln.strip()]
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and len(lines) == 1, lines
    assert fragment in lines[0], lines[0]


def _plot(*args):
    return runner.invoke(app, ["plot", *map(str, args)])


def test_plot_refuses_a_csv_missing_a_radar_column(result_dir, tmp_path):
    d = _copy(result_dir, tmp_path)
    csv = d / "trajectory.csv"
    rows = [ln.split(",") for ln in csv.read_text().splitlines()]
    drop = rows[0].index("rcs_dbsm_R1")
    csv.write_text("\n".join(",".join(r[:drop] + r[drop + 1:]) for r in rows) + "\n")
    _one_line_error(_plot(d), "differs from what summary.json recorded")
    # A bare trajectory (no summary to vouch for it) is read against the writer's columns.
    (d / "summary.json").unlink()
    _one_line_error(_plot(d, "--scenario", SMALL), "no column rcs_dbsm_R1")


def test_plot_of_a_missing_result_names_it(tmp_path):
    missing = tmp_path / "never-solved"
    _one_line_error(_plot(missing), f"{missing}: no such result folder")


def test_plot_refuses_another_scenarios_result(result_dir, tmp_path):
    d = _copy(result_dir, tmp_path)
    _one_line_error(_plot(d, "--scenario", SCENARIOS / "paper_scenario2.yaml"),
                    "is it another scenario's result")


def test_plot_refuses_a_binary_csv(result_dir, tmp_path):
    d = _copy(result_dir, tmp_path)
    (d / "trajectory.csv").write_bytes(bytes(range(256)) * 10)
    _one_line_error(_plot(d), "differs from what summary.json recorded")
    (d / "summary.json").unlink()
    _one_line_error(_plot(d, "--scenario", SMALL), "not a text CSV")


def test_plot_refuses_a_truncated_csv(result_dir, tmp_path):
    d = _copy(result_dir, tmp_path)
    csv = d / "trajectory.csv"
    text = csv.read_text()
    csv.write_text(text[: len(text) // 2])          # cut inside a row
    _one_line_error(_plot(d), "differs from what summary.json recorded")
    lines = text.splitlines(keepends=True)
    csv.write_text("".join(lines[: len(lines) // 2]))   # cut between rows
    _one_line_error(_plot(d), "differs from what summary.json recorded")
    csv.write_text(text[: len(text) // 2])
    (d / "summary.json").unlink()
    _one_line_error(_plot(d, "--scenario", SMALL), "incomplete")


def test_a_result_folder_plots_on_its_own_anywhere(result_dir, tmp_path):
    # Copied away from the scenario it came from, it re-plots from scenario.resolved.yaml.
    d = _copy(result_dir, tmp_path)
    summary = json.loads((d / "summary.json").read_text())
    summary["scenario"]["file"] = str(tmp_path / "gone.yaml")
    (d / "summary.json").write_text(json.dumps(summary))
    result = _plot(d)
    assert result.exit_code == 0, result.output
    assert (d / "plan_view.png").read_bytes().startswith(b"\x89PNG")


def test_plot_refuses_an_edited_resolved_scenario(result_dir, tmp_path):
    d = _copy(result_dir, tmp_path)
    resolved = d / "scenario.resolved.yaml"
    resolved.write_text(resolved.read_text().replace("y_km: 15.0", "y_km: 16.0"))
    _one_line_error(_plot(d), "differs from what summary.json recorded")


def test_plot_never_follows_the_scenario_a_summary_names(result_dir, tmp_path):
    # Without its resolved scenario the folder is incomplete; the file its summary names
    # (here one outside the folder holding a secret) is never opened.
    d = _copy(result_dir, tmp_path)
    (d / "scenario.resolved.yaml").unlink()
    elsewhere = tmp_path / "elsewhere.yaml"
    elsewhere.write_text("s3cret: line\n")
    summary = json.loads((d / "summary.json").read_text())
    summary["scenario"]["file"] = str(elsewhere)
    (d / "summary.json").write_text(json.dumps(summary))
    result = _plot(d)
    _one_line_error(result, "scenario.resolved.yaml: no such file")
    assert "s3cret" not in result.output


def test_plot_into_a_file_is_refused(result_dir, tmp_path):
    d = _copy(result_dir, tmp_path)
    target = tmp_path / "a-file"
    target.write_text("x")
    _one_line_error(_plot(d, "-o", target), "cannot write the figures")


@pytest.mark.parametrize("command", [["batch", str(SMALL)], ["sweep", str(SMALL)],
                                     ["solve", str(SMALL)]])
def test_output_that_is_a_file_is_refused_before_any_solve(tmp_path, command):
    target = tmp_path / "a-file"
    target.write_text("x")
    result = runner.invoke(app, [*command, "-o", str(target)])
    # Refused before planning: one line, and no stage was started.
    _one_line_error(result, "exists and is not a directory")
    assert "stage" not in result.output
    assert target.read_text() == "x"


def test_output_at_the_root_is_refused(tmp_path):
    _one_line_error(runner.invoke(app, ["solve", str(SMALL), "-o", "/"]), "refusing")


def test_infinite_timeout_is_refused(tmp_path):
    result = runner.invoke(app, ["batch", str(SMALL), "-o", str(tmp_path / "b"),
                                 "--timeout-s", "inf"])
    assert result.exit_code == 2 and "finite" in result.output
    assert "Traceback" not in result.output


def test_json_failure_is_json(tmp_path):
    # The radar 1 km from the end point: its quiet-aspect coverage (10 km) cannot be
    # entered and left within one exposure: infeasible, with a proof (exit 4).
    result = runner.invoke(app, ["solve", str(SMALL), "-o", str(tmp_path / "o"), "--json",
                                 "--set", "radars.0.x_km=30", "--set", "radars.0.y_km=1"])
    data = json.loads(result.stdout)
    assert data["exit_code"] == result.exit_code == 4 and "infeasible" in data["error"]


def _solves_under(out_dir: str) -> list[int]:
    """Pids of solve processes writing into out_dir (read from /proc)."""
    pids = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                cmd = open(f"/proc/{entry}/cmdline", "rb").read().split(b"\0")
            except OSError:
                continue
            if b"solve" in cmd and any(out_dir.encode() in c for c in cmd):
                pids.append(int(entry))
    return pids


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc")
def test_sigterm_to_batch_ends_its_solves(tmp_path):
    out = tmp_path / "batch"
    proc = subprocess.Popen([sys.executable, "-m", "radarplan", "batch",
                             str(SCENARIOS / "paper_scenario1.yaml"), "-o", str(out),
                             "--jobs", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while not _solves_under(str(out)) and time.time() < deadline:
        time.sleep(0.2)
    assert _solves_under(str(out)), "the batch never started a solve"
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=30)
    assert proc.returncode == 143
    deadline = time.time() + 10
    while _solves_under(str(out)) and time.time() < deadline:
        time.sleep(0.2)
    assert not _solves_under(str(out))


def test_ctrl_c_stops_a_solve_promptly_and_writes_nothing(tmp_path):
    out = tmp_path / "o"
    # Scenario 2, which plans for minutes: Scenario 1 can be planned and written within
    # the 4 s on an idle machine, and the signal then reaches a finished command.
    proc = subprocess.Popen([sys.executable, "-m", "radarplan", "solve",
                             str(SCENARIOS / "paper_scenario2.yaml"), "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Past the imports, inside the first stage: however loaded the machine, the signal
    # reaches the planner, not the interpreter's start.
    said = []
    for line in proc.stderr:
        said.append(line)
        if "stage 1:" in line:
            break
    time.sleep(1.0)
    sent = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    # It returns once every process holding the command's stderr has ended: a worker left
    # planning on after the command exited (the legs of Scenario 2) would hold it open.
    _, rest = proc.communicate(timeout=60)
    stderr = "".join(said) + rest
    waited = time.perf_counter() - sent
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not (out / "trajectory.csv").exists()
    # A bound on a hang, not a speed figure: before the watcher this took up to 16 s.
    assert waited < 10.0


def test_progress_is_timestamped_lines_when_not_a_terminal(tmp_path):
    result = runner.invoke(app, ["solve", str(SCENARIOS / "far_radar.yaml"), "-o",
                                 str(tmp_path / "o"), "--no-plots"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    stamped = [ln for ln in lines if re.match(r"^\[ *\d+\.\d s\] ", ln)]
    assert any("stage 1: no-rules solve" in ln for ln in stamped), lines
    assert any(re.search(r"done: no-rules solve in \d+\.\d s, \d+ iterations, converged", ln)
               for ln in stamped), lines


def test_a_long_silent_step_still_gets_a_progress_line():
    # One IPOPT iteration or one build can outlast the progress period (14 s was seen);
    # the heartbeat speaks meanwhile, from its own thread.
    import io

    from rich.console import Console

    from radarplan.app.cli import LiveReporter

    out = io.StringIO()
    reporter = LiveReporter(Console(file=out, force_terminal=False, width=200))
    reporter.PLAIN_EVERY_S = 0.2
    with reporter:
        reporter.stage("full solve")
        reporter.iteration({"iteration": 7, "objective": 1.0, "infeasibility": 0.1})
        time.sleep(1.0)     # the main thread busy and silent, as inside IPOPT
    beats = [ln for ln in out.getvalue().splitlines() if "still at work" in ln]
    assert beats and all(re.match(r"^\[ *\d+\.\d s\] stage 1: full solve \(\): after "
                                  r"iteration 7; still at work \d+ s later$", ln)
                         for ln in beats), out.getvalue()


def test_a_file_name_with_emoji_codes_prints_as_written(tmp_path):
    path = tmp_path / "b:smile:1.yaml"
    path.write_text("name: x\n")
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert result.output.startswith(f"{path}:1:1: route: required field is missing")


def test_short_help_option():
    assert runner.invoke(app, ["solve", "-h"]).exit_code == 0


def test_casadi_warnings_are_dropped_and_the_rest_of_stderr_passes():
    import io
    import sys

    from radarplan.common.quiet import casadi_warnings_hidden

    old, sys.stderr = sys.stderr, io.StringIO()
    try:
        with casadi_warnings_hidden():
            sys.stderr.write("CasADi - 2026-12-25 WARNING(\"solver:nlp_g failed: ")
            sys.stderr.write("NaN detected for output g\")\n")
            sys.stderr.write("[   1.0 s] sectors: iteration 3\n")
        with casadi_warnings_hidden(show=True):
            sys.stderr.write("CasADi - shown with -v\n")
        seen = sys.stderr.getvalue()
    finally:
        sys.stderr = old
    assert seen == "[   1.0 s] sectors: iteration 3\nCasADi - shown with -v\n"


def test_quiet_and_verbose_together_are_refused_on_every_command_that_has_both(tmp_path):
    for args in (["solve", str(SMALL)], ["simulate", str(SCENARIOS / "popup_threat.yaml")]):
        r = runner.invoke(app, [*args, "-q", "-v", "-o", str(tmp_path / "x")])
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert r.exit_code == 2 and lines == ["-q/--quiet and -v/--verbose: choose one"]
        assert not (tmp_path / "x").exists()


def test_export_to_standard_output_writes_no_file_named_dash(tmp_path, monkeypatch):
    import xml.etree.ElementTree as ET

    out = tmp_path / "out"
    solved(SMALL, out)
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["export", str(out), "--format", "gpx", "-o", "-",
                            "--origin", "46,8"])
    assert r.exit_code == 0, r.output
    assert not (tmp_path / "-").exists()
    root = ET.fromstring(r.stdout_bytes)
    assert root.tag == "{http://www.topografix.com/GPX/1/1}gpx"


def test_help_names_what_each_value_is_and_cuts_no_description():
    top = runner.invoke(app, ["--help"], terminal_width=100)
    listed = top.output.split("Commands:")[1]
    assert top.exit_code == 0 and "..." not in listed
    commands = re.findall(r"^  (\w+)\s{2,}", top.output, re.M)
    assert {"solve", "simulate", "replan", "export", "batch", "sweep", "plot",
            "validate"} <= set(commands)
    for name in commands:
        r = runner.invoke(app, [name, "--help"], terminal_width=100)
        assert r.exit_code == 0, name
        for internal in ("<list[str]>", "<int range>", "<float range>", "<str>", "<float>",
                         "<int>", "{scenario}", "{result}"):
            assert internal not in r.output, (name, internal)


def test_init_writes_templates_that_plan_and_never_a_file_over_another(tmp_path):
    plane, geo = tmp_path / "mine.yaml", tmp_path / "geo.yaml"
    assert runner.invoke(app, ["init", str(plane)]).exit_code == 0
    assert runner.invoke(app, ["init", str(geo), "--geo"]).exit_code == 0
    r = runner.invoke(app, ["solve", str(plane), "--no-plots", "-q", "-o", str(tmp_path / "o")])
    assert r.exit_code == 0, r.output      # won as it stands
    r = runner.invoke(app, ["validate", str(geo)])
    assert r.exit_code == 0, r.output
    from radarplan.inputs.loader import load_scenario
    placed = load_scenario(geo)
    assert placed.origin is not None
    # Its sites are where its comments say: A 30 km west of the origin, R1 15 km north.
    assert placed.route.start.x_km == pytest.approx(-30.0, abs=0.5)
    assert placed.radars[0].y_km == pytest.approx(15.0, abs=0.1)
    before = plane.read_bytes()
    r = runner.invoke(app, ["init", str(plane)])
    assert r.exit_code == 2 and "exists" in r.output and plane.read_bytes() == before


def test_the_schema_accepts_every_shipped_scenario_and_refuses_what_the_loader_refuses():
    import jsonschema
    import yaml

    r = runner.invoke(app, ["schema"])
    assert r.exit_code == 0
    schema = json.loads(r.output)
    shipped = [*SCENARIOS.glob("*.yaml"), *SCENARIOS.glob("terrain/*.yaml")]
    assert len(shipped) >= 6
    for path in shipped:
        jsonschema.validate(yaml.safe_load(path.read_text()), schema)
    data = yaml.safe_load((SCENARIOS / "paper_scenario1.yaml").read_text())
    for field, value in (("p_low", 1.0), ("p_low", 0.0), ("t_loss_s", -5.0)):
        bad = json.loads(json.dumps(data))
        bad["game"][field] = value
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)
    bad = json.loads(json.dumps(data))
    bad["game"]["p_lo"] = 0.2                 # a typo: no unknown fields
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)
