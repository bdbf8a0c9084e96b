"""Figures render from a solve's outputs and show what the CSV says."""

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from radarplan.cli import app
from radarplan.plot import FIGURES, kind_segments, read_trajectory

runner = CliRunner()
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("plot") / "out"
    result = runner.invoke(app, ["solve", str(ROOT / "tests" / "data" / "small_crossing.yaml"),
                                 "-o", str(out), "--quiet"])
    assert result.exit_code == 0, result.output
    return out


def test_solve_writes_every_figure(solved):
    for name in FIGURES:
        data = (solved / f"{name}.png").read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 20_000


def test_plot_command_svg_from_the_csv(solved, tmp_path):
    result = runner.invoke(app, ["plot", str(solved / "trajectory.csv"), "--format", "svg",
                                 "-o", str(tmp_path), "--dpi", "60"])
    assert result.exit_code == 0, result.output
    for name in FIGURES:
        assert (tmp_path / f"{name}.svg").read_text().lstrip().startswith("<?xml")


def test_red_segments_match_the_exposure_phases(solved):
    tr = read_trajectory(solved / "trajectory.csv")
    red = [sl for kind, sl in kind_segments(tr) if kind == "exposure"]
    phases = {p for p, k in zip(tr["phase"], tr["phase_kind"], strict=True) if k == "exposure"}
    assert len(red) == len(phases) >= 1
    for sl in red:
        assert np.all(tr["phase_kind"][sl][:-1] == "exposure")


def test_plot_rejects_what_is_not_a_trajectory(tmp_path):
    bad = tmp_path / "trajectory.csv"
    bad.write_text("a,b\n1,2\n")
    result = runner.invoke(app, ["plot", str(bad), "--scenario",
                                 str(ROOT / "tests" / "data" / "small_crossing.yaml")])
    assert result.exit_code == 2 and "not a radarplan trajectory" in result.output
    missing = runner.invoke(app, ["plot", str(tmp_path)])
    assert missing.exit_code == 2 and "--scenario" in missing.output
