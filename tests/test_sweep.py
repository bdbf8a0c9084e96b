"""Weight sweeps and the Pareto front."""

import csv

from conftest import ROOT
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.app.sweep import SweepPoint, grid, mark_dominated

runner = CliRunner()


def _terms(time_s, pd, fuel_kg):
    return {"time_s": time_s, "stealth_pd": pd, "fuel_kg": fuel_kg}


def test_dominance_by_hand():
    a = SweepPoint({"time": 1}, "won", _terms(100.0, 0.10, 50.0))
    b = SweepPoint({"stealth_pd": 1}, "won", _terms(120.0, 0.10, 60.0))  # worse than a
    c = SweepPoint({"fuel": 1}, "won", _terms(130.0, 0.05, 40.0))   # a trade-off against a
    d = SweepPoint({"time": 1}, "lost", _terms(90.0, 0.01, 30.0))   # best numbers, but lost
    mark_dominated([a, b, c, d])
    assert (a.dominated, b.dominated, c.dominated, d.dominated) == (False, True, False, True)


def test_grid_skips_the_all_zero_point_and_names_every_term():
    points = grid({"time": [0, 1], "fuel": [0, 1]})
    assert points == [{"time": 0.0, "stealth_pd": 0.0, "fuel": 1.0},
                      {"time": 1.0, "stealth_pd": 0.0, "fuel": 0.0},
                      {"time": 1.0, "stealth_pd": 0.0, "fuel": 1.0}]


def test_grid_refuses_an_unknown_term():
    import pytest
    with pytest.raises(ValueError, match="unknown objective term 'tyme'"):
        grid({"tyme": [1]})


def test_sweep_over_three_points(tmp_path):
    out = tmp_path / "sweep"
    result = runner.invoke(app, ["sweep", str(ROOT / "tests" / "data" / "small_crossing.yaml"),
                                 "--weight", "time=0,1", "--weight", "fuel=0,1", "-o", str(out)])
    assert result.exit_code == 0, result.output
    with (out / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3
    assert any(r["dominated"] == "False" and r["verdict"] == "won" for r in rows)
    assert (out / "pareto.png").read_bytes().startswith(b"\x89PNG")
    times = {(float(r["w_time"]), float(r["w_fuel"])): float(r["time_s"]) for r in rows}
    # Time weight only must fly no slower than fuel weight only.
    assert times[(1.0, 0.0)] <= times[(0.0, 1.0)]


def test_sweep_on_a_dask_cluster(tmp_path):
    import pytest
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "sweep"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        result = runner.invoke(app, ["sweep", str(ROOT / "tests" / "data" / "small_crossing.yaml"),
                                     "--weight", "time=1", "--weight", "fuel=0,1", "-o", str(out),
                                     "--dask", cluster.scheduler_address])
    assert result.exit_code == 0, result.output
    with (out / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["verdict"] for r in rows] == ["won", "won"]


def test_a_sweep_point_is_never_worse_than_solving_it_alone(tmp_path):
    # Each point after the first also starts from the default, as `solve` does, and keeps
    # the better plan: so its objective is at most the single solve's.
    import json
    out = tmp_path / "sweep"
    result = runner.invoke(app, ["sweep", str(ROOT / "tests" / "data" / "small_crossing.yaml"),
                                 "--weight", "fuel=0,1", "--weight", "time=1", "-o", str(out)])
    assert result.exit_code == 0, result.output
    single = tmp_path / "single"
    solved = runner.invoke(app, ["solve", str(ROOT / "tests" / "data" / "small_crossing.yaml"),
                                 "-o", str(single), "-q", "--no-plots", "--set",
                                 "objective={weights: {fuel: 1, time: 1}}"])
    assert solved.exit_code == 0, solved.output
    alone = json.loads((single / "summary.json").read_text())["objective"]["value"]
    swept = json.loads((out / "w_fuel1_stealth_pd0_time1" / "summary.json").read_text())
    assert swept["objective"]["value"] <= alone + 1e-9
