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

    from radarplan.app.cli import app

    r = CliRunner().invoke(app, ["solve", str(scenario), "-o", str(out), "--quiet",
                                 "--no-plots", *args])
    assert r.exit_code == 0, r.output
    return out


@pytest.fixture
def scenario1_text() -> str:
    return (SCENARIOS / "paper_scenario1.yaml").read_text()


class Hung(Exception):
    """A command or read did not end within its time: a hang, not a slow machine."""


def within_s(seconds: int, what: str):
    """A context that raises Hung when its body runs longer than ``seconds``."""
    import contextlib
    import signal

    @contextlib.contextmanager
    def alarm():
        def ring(*_):
            raise Hung(f"{what} hung")

        old = signal.signal(signal.SIGALRM, ring)
        signal.alarm(seconds)
        try:
            yield
        finally:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, old)

    return alarm()


SECRET = "s3cret-password-line"   # in files a hostile input points at; never to be echoed
LOCATED_LINE = r"^[^\n]+?(:\d+(:\d+)?)?: ([^:\n]+: )?.+$"


def handled(result, code: int, fragment: str, located: bool) -> None:
    """A command met a hostile input well: the exit code, the fragment, no traceback, no
    secret, no control characters, and (``located``) every line a located message."""
    import re

    output = result.output
    assert not isinstance(result.exception, (Hung, RecursionError, MemoryError)), \
        result.exception
    assert result.exit_code == code, output
    assert "Traceback" not in output
    assert fragment in output, output
    assert SECRET not in output
    assert not re.search(r"[\x00-\x08\x0b-\x1f\x7f]", output), repr(output)
    if located:
        lines = [ln for ln in output.splitlines() if ln.strip()]
        assert lines and all(re.match(LOCATED_LINE, ln) for ln in lines), lines


def place(folder: Path, files: dict) -> None:
    """Put a case's files in ``folder``: text, bytes, "dir", "fifo" or ("link", target)."""
    for name, data in files.items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        if data == "dir":
            target.mkdir()
        elif data == "fifo":
            os.mkfifo(target)
        elif isinstance(data, tuple):
            target.symlink_to(data[1])
        elif isinstance(data, bytes):
            target.write_bytes(data)
        else:
            target.write_text(data)
