"""Batch runs: failures stay local, tables tell each scenario's fate."""

import csv

import pytest
from conftest import ROOT
from typer.testing import CliRunner

from radarplan.app.cli import app

runner = CliRunner()


@pytest.fixture
def mixed_dir(tmp_path):
    d = tmp_path / "scenarios"
    d.mkdir()
    (d / "good.yaml").write_text((ROOT / "tests" / "data" / "small_crossing.yaml").read_text())
    (d / "broken.yaml").write_text("name: broken\nroute: 5\n")
    return d


def _table(out):
    with (out / "summary.csv").open() as fh:
        return {row["scenario"].rsplit("/", 1)[-1]: row for row in csv.DictReader(fh)}


def test_one_broken_one_good(mixed_dir, tmp_path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(mixed_dir), "-o", str(out), "--jobs", "2"])
    assert result.exit_code == 1, result.output
    rows = _table(out)
    assert rows["good.yaml"]["verdict"] == "won" and rows["good.yaml"]["exit_status"] == "won"
    assert rows["broken.yaml"]["exit_status"] == "bad input"
    assert "1 of 2 scenarios won." in (out / "summary.md").read_text()
    assert (out / "good" / "trajectory.csv").exists()


def test_all_won_exits_zero_and_overrides_apply(tmp_path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(ROOT / "tests" / "data" / "small_crossing.yaml"),
                                 "-o", str(out), "--set", "route.end.x_km=25"])
    assert result.exit_code == 0, result.output
    assert float(_table(out)["small_crossing.yaml"]["distance_km"]) == pytest.approx(55, abs=1)


def test_timeout_is_recorded(tmp_path):
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(ROOT / "scenarios" / "paper_scenario2.yaml"),
                                 "-o", str(out), "--timeout-s", "1"])
    assert result.exit_code == 1
    assert _table(out)["paper_scenario2.yaml"]["exit_status"] == "timeout"


def test_batch_on_a_dask_cluster(mixed_dir, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        out = tmp_path / "out"
        result = runner.invoke(app, ["batch", str(mixed_dir), "-o", str(out), "--dask",
                                     cluster.scheduler_address])
    assert result.exit_code == 1, result.output
    rows = _table(out)
    assert rows["good.yaml"]["verdict"] == "won" and rows["broken.yaml"]["exit_status"] == "bad input"


def test_a_long_batch_says_which_scenarios_are_still_at_work(tmp_path):
    # One line per finished scenario can be minutes apart; meanwhile the pool names the
    # scenarios running and for how long.
    from radarplan.app.batch import run_batch

    path = tmp_path / "good.yaml"
    path.write_text((ROOT / "tests" / "data" / "small_crossing.yaml").read_text())
    heard = []
    results = run_batch([path], tmp_path / "out", 1, None, [], on_wait=heard.append,
                        every_s=0.3)
    assert results[0].verdict == "won"
    assert heard and all(len(h) == 1 and h[0][0] == path for h in heard)
    seconds = [h[0][1] for h in heard]
    assert seconds == sorted(seconds) and seconds[-1] <= results[0].solve_wall_s + 1.0
