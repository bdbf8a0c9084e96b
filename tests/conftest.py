import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"


def read_columns(path: Path) -> dict:
    """A CSV file's columns as numpy arrays: numbers where every cell is one, else text
    (read here, not with the project's own reader, so the tests check it independently)."""
    import csv

    import numpy as np

    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    out = {}
    for key in rows[0]:
        cells = [r[key] for r in rows]
        try:
            out[key] = np.array(cells, dtype=float)
        except ValueError:
            out[key] = np.array(cells)
    return out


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
