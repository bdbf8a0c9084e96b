"""A result folder: written whole, standing on its own, readable by other tools."""

import json
from importlib import metadata
from pathlib import Path

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.inputs.loader import load_scenario
from radarplan.results.writer import OutputError, claim

runner = CliRunner()
SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("res") / "out"
    r = runner.invoke(app, ["solve", str(SMALL), "-o", str(out), "--quiet", "--no-plots",
                            "--set", "game.t_loss_s=50"])
    assert r.exit_code == 0, r.output
    return out


def test_the_resolved_scenario_is_the_scenario_planned(result):
    resolved = load_scenario(result / "scenario.resolved.yaml")
    original = load_scenario(SMALL, ["game.t_loss_s=50"])
    assert resolved == original
    summary = json.loads((result / "summary.json").read_text())
    assert summary["overrides"] == ["game.t_loss_s=50"]
    assert summary["schema_version"] == 2 and summary["created_utc"].endswith("+00:00")


def test_an_inline_table_round_trips(tmp_path):
    folder = tmp_path / "t"
    folder.mkdir()
    (folder / "rcs.csv").write_text("azimuth_deg,rcs_dbsm\n0,-25\n90,-15\n180,-10\n270,-15\n"
                                    "360,-25\n")
    (folder / "s.yaml").write_text(SMALL.read_text() + "uav:\n  rcs: {model: table, file: "
                                   "rcs.csv}\n")
    import yaml

    from radarplan.results.writer import resolved_scenario
    s = load_scenario(folder / "s.yaml")
    (folder / "r.yaml").write_text(yaml.safe_dump(resolved_scenario(s)))
    again = load_scenario(folder / "r.yaml")
    assert again.uav.rcs.table[1] == [-25.0, -15.0, -10.0, -15.0, -25.0]
    assert again.uav.rcs.file is None


def test_input_hashes_are_those_of_the_files_as_read(tmp_path):
    import hashlib

    from radarplan.results.writer import inputs_record

    folder = tmp_path / "t"
    folder.mkdir()
    # A byte-order mark, as a spreadsheet writes it: hashed as the bytes on disk.
    table = b"\xef\xbb\xbfazimuth_deg,rcs_dbsm\r\n0,-25\r\n90,-15\r\n180,-10\r\n360,-25\r\n"
    (folder / "rcs.csv").write_bytes(table)
    grid = "ncols 5\nnrows 5\nxllcorner -250000\nyllcorner -250000\ncellsize 100000\n" \
           + "\n".join(["0 10 20 10 0"] * 5) + "\n"
    (folder / "dem.asc").write_text(grid)
    (folder / "s.yaml").write_text(SMALL.read_text() + "uav:\n  rcs: {model: table, file: "
                                   "rcs.csv}\nworld: {terrain: {file: dem.asc}}\n")
    record = inputs_record(folder / "s.yaml", load_scenario(folder / "s.yaml"))
    assert record["rcs_table"]["sha256"] == hashlib.sha256(table).hexdigest()
    assert record["terrain"]["sha256"] == hashlib.sha256(grid.encode()).hexdigest()


def test_versions_name_every_runtime_dependency_and_ipopt(result):
    import casadi
    summary = json.loads((result / "summary.json").read_text())
    versions = summary["versions"]
    required = [r.split(">")[0].split("=")[0].split("[")[0].strip()
                for r in metadata.requires("radarplan") if "extra ==" not in r]
    for name in required:
        assert versions[name] == metadata.version(name)
    libs = [p.name for p in Path(casadi.__file__).parent.glob("libipopt.so.*.*.*")]
    assert any(lib.endswith(versions["ipopt"]) for lib in libs), (libs, versions["ipopt"])
    assert summary["inputs"]["scenario"]["sha256"] == summary["scenario"]["sha256"]


def test_pandas_reads_the_trajectory_in_one_line(result):
    pd = pytest.importorskip("pandas")
    frame = pd.read_csv(result / "trajectory.csv")
    assert {"time_s", "n_y_g", "pd_R1", "fuel_kg"} <= set(frame.columns)
    assert (frame["fuel_kg"] >= 0).all() and frame["fuel_kg"].is_monotonic_increasing
    assert frame["time_s"].diff().dropna().round(9).eq(0.1).all()


def test_a_second_run_into_a_locked_folder_fails_clearly(tmp_path):
    out = tmp_path / "out"
    lock = claim(out)
    try:
        r = runner.invoke(app, ["solve", str(SMALL), "-o", str(out), "--quiet"])
        assert r.exit_code == 2 and "another radarplan run" in r.output
    finally:
        lock.close()


def test_a_folder_with_foreign_files_is_never_replaced(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    r = runner.invoke(app, ["solve", str(SMALL), "-o", str(out), "--quiet"])
    assert r.exit_code == 2 and "did not write" in r.output
    assert (out / "notes.txt").read_text() == "mine"


def test_leftovers_of_a_killed_run_are_cleaned_or_restored(tmp_path):
    out = tmp_path / "out"
    half = tmp_path / ".out.radarplan-new-abc"
    half.mkdir()
    (half / "trajectory.csv").write_text("partial")
    # Killed between the two renames: the old result is put back.
    old = tmp_path / ".out.radarplan-123-old"
    old.mkdir()
    (old / "summary.json").write_text("{}")
    lock = claim(out)
    lock.close()
    assert not half.exists() and not old.exists()
    assert (out / "summary.json").read_text() == "{}"


def test_claim_refuses_a_file(tmp_path):
    target = tmp_path / "f"
    target.write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        claim(target)


def test_every_map_format_the_command_line_offers_has_a_writer():
    from radarplan.results.export import WRITERS
    from radarplan.results.formats import MAP_FORMATS

    assert set(WRITERS) == set(MAP_FORMATS)
