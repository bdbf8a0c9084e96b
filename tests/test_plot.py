"""Figures render from a solve's outputs and show what the CSV says."""

import numpy as np
import pytest
from conftest import ROOT
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.results.figures import FIGURES, kind_segments, read_trajectory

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


def test_pdf_and_interactive_html(solved, tmp_path):
    pdf = runner.invoke(app, ["plot", str(solved), "--format", "pdf", "-o", str(tmp_path)])
    assert pdf.exit_code == 0, pdf.output
    assert (tmp_path / "plan_view.pdf").read_bytes().startswith(b"%PDF")
    pytest.importorskip("plotly")
    html = runner.invoke(app, ["plot", str(solved), "--format", "html", "-o", str(tmp_path)])
    assert html.exit_code == 0, html.output
    page = (tmp_path / "plan_view.html").read_text()
    assert "Plotly.newPlot" in page and '"R1"' in page


def test_labels_beside_close_points_do_not_overlap():
    # Two points 300 m apart (as T1 and R5 of Scenario 2): their labels must not overlap.
    import matplotlib.pyplot as plt

    from radarplan.results.figures import _Labels
    fig, ax = plt.subplots()
    ax.set_xlim(-50, 50)
    ax.set_ylim(-50, 50)
    labels = _Labels(ax)
    labels.place("R5 (S)", (0.0, 0.0))
    labels.place("T1", (0.3, 0.0))
    labels.place("T1b", (0.0, 0.3))
    a, b, c = labels.boxes
    assert not a.overlaps(b) and not a.overlaps(c) and not b.overlaps(c)
    plt.close(fig)


def test_the_plan_view_draws_the_quiet_coverage_at_p_low(solved):
    # The radar equation alone: R1's quiet aspect is the -20 dBsm base, whose p_low range
    # is its 10 km reference point, so 1 km up the contour is the circle of radius
    # sqrt(10^2 - 1^2) km round the site (the loudest aspect's lies beyond the figure).
    import matplotlib.pyplot as plt

    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.world import build_world
    from radarplan.results.figures import _coverage
    s = load_scenario(ROOT / "tests" / "data" / "small_crossing.yaml")
    fig, ax = plt.subplots()
    _coverage(ax, build_world(s), s, (-30.0, 30.0, -10.0, 20.0), 1000.0)
    paths = [p for c in ax.collections for p in getattr(c, "get_paths", lambda: [])()
             if len(p.vertices) > 20]
    radius = np.hypot(paths[-1].vertices[:, 0] - 0.0, paths[-1].vertices[:, 1] - 15.0)
    plt.close(fig)
    expected = np.sqrt(10.0**2 - 1.0**2)
    assert np.median(radius) == pytest.approx(expected, rel=0.02)
