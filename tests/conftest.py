import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


def solved(scenario: Path, out: Path, *args: str) -> Path:
    """``radarplan solve SCENARIO -o OUT --quiet --no-plots ARGS``, which must succeed."""
    from typer.testing import CliRunner

    from radarplan.cli import app

    r = CliRunner().invoke(app, ["solve", str(scenario), "-o", str(out), "--quiet",
                                 "--no-plots", *args])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture
def scenario1_text() -> str:
    return (SCENARIOS / "paper_scenario1.yaml").read_text()
