"""A property-based fuzzer over result folders: CSV cells, JSON values and YAML lines
mutated, files deleted, swapped or replaced by FIFOs, directories and links, resealed or
not.  Whatever it makes, reading it back (what plot, export and replan do) either works
or ends in one ResultProblem line: never another exception; what reads back is exported
as strict JSON.

``make test`` runs FAST_EXAMPLES; ``pytest -m slow tests/test_result_fuzz.py`` the full
2000.
"""

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import pytest
from conftest import ROOT, within_s
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from radarplan.app.cli import app

FAST_EXAMPLES = 150
FULL_EXAMPLES = 2000
SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"
FILES = ("trajectory.csv", "summary.json", "scenario.resolved.yaml", "terrain.asc")
CELLS = ["nan", "inf", "-inf", "", "1e309", "x", "0", "-1", "1e300", "9" * 5000, "\x00",
         '"', "stealth", "exposure", "free", "2", "0.5", "-90", "1e-300", "ñ", "1,2"]
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats(allow_nan=False)
    | st.text(max_size=20), lambda inner: st.lists(inner, max_size=3)
    | st.dictionaries(st.text(max_size=8), inner, max_size=3), max_leaves=8)


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A real result (with an origin, so every reader applies), its trajectory cut to 40
    rows and resealed so that each example reads fast."""
    root = tmp_path_factory.mktemp("fuzz")
    scenario = root / "geo.yaml"
    scenario.write_text("origin: {lat_deg: 46.0, lon_deg: 8.0}\n" + SMALL.read_text())
    out = root / "r"
    r = CliRunner().invoke(app, ["solve", str(scenario), "-o", str(out), "-q", "--no-plots"])
    assert r.exit_code == 0, r.output
    lines = (out / "trajectory.csv").read_text().splitlines()
    (out / "trajectory.csv").write_text("\n".join(lines[:41]) + "\n")
    _reseal(out)
    return out


def _reseal(folder: Path) -> None:
    path = folder / "summary.json"
    if not path.is_file():   # a FIFO put there by a mutation would block this read
        return
    try:
        data = json.loads(path.read_text(errors="replace"))
        files = data.get("files")
    except (OSError, ValueError, UnicodeDecodeError, AttributeError):
        return
    if not isinstance(files, dict):
        return
    for name in FILES:
        p = folder / name
        if p.is_file() and not p.is_symlink():
            files[name] = {"sha256": hashlib.sha256(p.read_bytes()).hexdigest()}
    path.write_text(json.dumps(data))


def _replace(path: Path, kind: str) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dir":
        path.mkdir()
    elif kind == "link_out":
        (path.parent.parent / "outside.txt").write_text("s3cret\n")
        path.symlink_to("../outside.txt")


def _mutate_csv(folder: Path, op, data) -> None:
    path = folder / "trajectory.csv"
    if not path.is_file():
        return
    rows = [ln.split(",") for ln in path.read_text(errors="replace").splitlines()]
    if not rows:
        return
    if op == "cell":
        r, c, v = data
        row = rows[r % len(rows)]
        if row:
            row[c % len(row)] = v
    elif op == "drop_row" and len(rows) > 1:
        del rows[1 + data[0] % (len(rows) - 1)]
    elif op == "drop_column":
        k = data[1] % len(rows[0])
        rows = [row[:k] + row[k + 1:] for row in rows]
    elif op == "swap_header":
        a, b = data[0] % len(rows[0]), data[1] % len(rows[0])
        rows[0][a], rows[0][b] = rows[0][b], rows[0][a]
    text = "\n".join(",".join(row) for row in rows) + "\n"
    if op == "truncate":
        text = text[: data[0] % max(len(text), 1)]
    path.write_text(text)


def _mutate_json(folder: Path, key, value) -> None:
    path = folder / "summary.json"
    if not path.is_file():
        return
    try:
        data = json.loads(path.read_text(errors="replace"))
    except (OSError, ValueError, UnicodeDecodeError):
        return
    if not isinstance(data, dict):
        return
    if key.startswith("files."):
        files = data.get("files")
        if isinstance(files, dict):
            files[key.split(".", 1)[1]] = value
    else:
        data[key] = value
    path.write_text(json.dumps(data))


def _mutate_yaml(folder: Path, line: int, text: str) -> None:
    path = folder / "scenario.resolved.yaml"
    if not path.is_file():
        return
    lines = path.read_text(errors="replace").splitlines()
    if lines:
        lines[line % len(lines)] = text
    path.write_text("\n".join(lines) + "\n")


MUTATIONS = st.one_of(
    st.tuples(st.just("csv"), st.sampled_from(["cell", "drop_row", "drop_column",
                                               "swap_header", "truncate"]),
              st.tuples(st.integers(0, 10**6), st.integers(0, 10**6), st.sampled_from(CELLS))),
    st.tuples(st.just("json"), st.sampled_from(["created_utc", "files", "scenario",
                                                "files.trajectory.csv",
                                                "files.scenario.resolved.yaml",
                                                "files.terrain.asc", "schema_version"]),
              JSON_VALUES),
    st.tuples(st.just("yaml"), st.integers(0, 10**6),
              st.sampled_from(["", "name: other", "  x_km: 1e400", "radars: []", "<<: *x",
                               "  - {name: R1}", "origin: null", "world: {terrain: {file: "
                               "terrain.asc}}", "route: 1", "\t", "solver: {method: x}"])),
    st.tuples(st.just("file"), st.sampled_from(FILES),
              st.sampled_from(["delete", "fifo", "dir", "link_out", "garbage", "swap"])),
)


def _apply(folder: Path, mutation) -> None:
    kind, a, b = mutation
    if kind == "csv":
        _mutate_csv(folder, a, b)
    elif kind == "json":
        _mutate_json(folder, a, b)
    elif kind == "yaml":
        _mutate_yaml(folder, a, b)
    elif b == "garbage":
        _replace(folder / a, "delete")
        (folder / a).write_bytes(bytes(range(256)))
    elif b == "swap":
        other = folder / ("summary.json" if a != "summary.json" else "trajectory.csv")
        if (folder / a).is_file() and other.is_file():
            x, y = (folder / a).read_bytes(), other.read_bytes()
            (folder / a).write_bytes(y)
            other.write_bytes(x)
    else:
        _replace(folder / a, b)


def _read_back(folder: Path) -> None:
    """What plot, export and replan read, each either fine or a ResultProblem."""
    from radarplan.app.simulate import stored_flight
    from radarplan.physics.world import build_world
    from radarplan.results.reader import ResultProblem, open_result, start_time

    try:
        opened = open_result(folder)
    except ResultProblem as exc:
        assert "\n" not in str(exc) and str(exc).strip()
        event("refused")
        return
    try:
        start_time(opened.summary, None)
    except ResultProblem:
        pass
    world = build_world(opened.scenario)
    stored_flight(opened.scenario, world, opened.trajectory.columns)
    event("read back whole")
    # What reads back whole is exported too: the writers meet the values read.
    target = folder.parent / "map.geojson"
    r = CliRunner().invoke(app, ["export", str(folder), "--format", "geojson", "-o", str(target)])
    assert r.exit_code in (0, 2) and "internal error" not in r.output, r.output
    if r.exit_code == 0:
        json.loads(target.read_text(), parse_constant=_no_constant)


def _no_constant(name):
    raise AssertionError(f"the export holds {name}: not JSON")


def _property(base, mutations, reseal):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "inner" / "r"
        shutil.copytree(base, folder)
        for m in mutations:
            _apply(folder, m)
        if reseal:
            _reseal(folder)
        with within_s(20, "reading the result back"):
            _read_back(folder)


CASES = given(mutations=st.lists(MUTATIONS, min_size=1, max_size=3), reseal=st.booleans())
SETTINGS = dict(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@settings(max_examples=FAST_EXAMPLES, **SETTINGS)
@CASES
def test_a_mutated_result_folder_reads_back_or_says_why(base, mutations, reseal):
    _property(base, mutations, reseal)


@pytest.mark.slow
@settings(max_examples=FULL_EXAMPLES, **SETTINGS)
@CASES
def test_a_mutated_result_folder_reads_back_or_says_why_full(base, mutations, reseal):
    _property(base, mutations, reseal)
