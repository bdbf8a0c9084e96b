"""Reading a result folder back as a sealed record (``plot``, ``export``, ``replan``).

``summary.json`` vouches for the files beside it by their sha256; every file read back is
checked against it before it is parsed, from the very bytes that were hashed.  Only the
folder's own fixed file names are opened (never a path a summary names), each a regular
file inside the folder; the trajectory must carry exactly the columns its scenario's
writer gives it, every number finite.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from radarplan.common.files import FileProblem, read_bytes, read_json, sha256_hex

MAX_TRAJECTORY_BYTES = 512 << 20
MAX_SUMMARY_BYTES = 16 << 20
MAX_RESOLVED_BYTES = 16 << 20
TRAJECTORY = "trajectory.csv"
SUMMARY = "summary.json"
RESOLVED = "scenario.resolved.yaml"
TEXT_COLUMNS = ("phase", "phase_kind")


class ResultProblem(Exception):
    """One line: what is wrong with the result folder, naming the file."""


@dataclass
class Trajectory:
    columns: dict[str, np.ndarray]
    radars: list[str]

    def __getitem__(self, key: str) -> np.ndarray:
        return self.columns[key]

    @property
    def t(self) -> np.ndarray:
        return self.columns["time_s"]


@dataclass
class OpenedResult:
    folder: Path
    csv_path: Path
    scenario: object              # radarplan.inputs.scenario.Scenario
    trajectory: Trajectory
    summary: dict | None
    files: list[Path] = field(default_factory=list)   # every file read: not to be written


def _bytes(path: Path, cap: int, folder: Path) -> bytes:
    try:
        return read_bytes(path, cap, str(path), within=folder)
    except FileProblem as exc:
        raise ResultProblem(str(exc)) from None


def _sealed(path: Path, cap: int, folder: Path, seals: dict | None) -> bytes:
    """The file's bytes, checked against the summary's seal when there is a summary."""
    data = _bytes(path, cap, folder)
    if seals is not None:
        entry = seals.get(path.name)
        recorded = entry.get("sha256") if isinstance(entry, dict) else None
        if not isinstance(recorded, str):
            raise ResultProblem(f"{path}: summary.json records no sha256 for it; not a "
                                "result radarplan wrote")
        if recorded != sha256_hex(data):
            raise ResultProblem(f"{path}: its content differs from what summary.json "
                                "recorded (truncated or edited?)")
    return data


def read_summary(folder: Path) -> dict | None:
    """summary.json, or None when the folder has none."""
    path = folder / SUMMARY
    if not path.exists() and not path.is_symlink():
        return None
    try:
        data = read_json(path, MAX_SUMMARY_BYTES, str(path), within=folder)
    except FileProblem as exc:
        raise ResultProblem(str(exc)) from None
    if not isinstance(data, dict):
        raise ResultProblem(f"{path}: not a readable summary (not a mapping)")
    files = data.get("files")
    if files is not None and not isinstance(files, dict):
        raise ResultProblem(f"{path}: files: must be a mapping of file name to sha256")
    return data


def open_result(result: Path, scenario_file: Path | None = None) -> OpenedResult:
    """The result at ``result`` (a folder, or its trajectory.csv) with its scenario: the
    folder's resolved scenario, or ``scenario_file`` when given."""
    from radarplan.inputs.loader import ScenarioError, load_scenario

    result = Path(result)
    if not result.exists():
        raise ResultProblem(f"{result}: no such result folder or trajectory file")
    folder = result if result.is_dir() else result.parent
    csv_path = folder / TRAJECTORY if result.is_dir() else result
    summary = read_summary(folder)
    seals = None if summary is None else (summary.get("files") or {})
    if summary is None and scenario_file is None:
        raise ResultProblem(f"{folder}: no summary.json, so nothing vouches for its files; "
                            "pass --scenario to read a bare trajectory")
    read: list[Path] = [folder / SUMMARY] if summary is not None else []
    trajectory_bytes = _sealed(csv_path, MAX_TRAJECTORY_BYTES, folder,
                               seals if csv_path.name == TRAJECTORY else None)
    read.append(csv_path)
    if scenario_file is None:
        resolved = folder / RESOLVED
        _sealed(resolved, MAX_RESOLVED_BYTES, folder, seals)
        read.append(resolved)
        _check_terrain(folder, seals, read)
        scenario_file = resolved
    try:
        scenario = load_scenario(scenario_file)
    except ScenarioError as exc:
        raise ResultProblem(str(exc.problems[0])) from None
    trajectory = parse_trajectory(trajectory_bytes, csv_path, scenario)
    return OpenedResult(folder, csv_path, scenario, trajectory, summary, read)


def _check_terrain(folder: Path, seals: dict | None, read: list[Path]) -> None:
    """The DEM kept beside the resolved scenario, when the summary seals one (the
    resolved scenario, sealed too, is what names it)."""
    from radarplan.results.writer import TERRAIN_FILE

    path = folder / TERRAIN_FILE
    if seals is not None and (TERRAIN_FILE in seals or path.exists() or path.is_symlink()):
        from radarplan.inputs.dem_file import MAX_DEM_BYTES
        _sealed(path, MAX_DEM_BYTES, folder, seals)
        read.append(path)


def expected_columns(scenario, radars: list[str]) -> list[str]:
    return expected_columns_of(scenario.origin is not None, scenario.world.terrain is not None,
                               radars)


def expected_columns_of(geodetic: bool, terrain: bool, radars: list[str]) -> list[str]:
    from radarplan.results.writer import csv_columns

    return csv_columns(radars, geodetic, terrain)


def parse_trajectory(data: bytes, path: Path, scenario=None) -> Trajectory:
    """A trajectory.csv's bytes, checked whole: the writer's columns for ``scenario`` (its
    radars, and its threats for a flown mission), every row complete, every number
    finite, time running forwards."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ResultProblem(f"{path}: not a text CSV file") from None
    try:
        reader = csv.reader(io.StringIO(text, newline=""))
        header = next(reader, [])
        rows = list(reader)
    except csv.Error as exc:
        raise ResultProblem(f"{path}: not a readable CSV ({exc})") from None
    radars = [c[len("pd_"):] for c in header if c.startswith("pd_") and c != "pd_network"]
    base = [c for c in expected_columns_of(False, False, []) if c not in header]
    if base:
        raise ResultProblem(f"{path}: not a radarplan trajectory (no column {base[0]})")
    if scenario is not None:
        names = [r.name for r in scenario.radars]
        with_threats = names + [t.name for t in scenario.threats]
        if header not in (expected_columns(scenario, names),
                          expected_columns(scenario, with_threats)):
            if sorted(radars) not in (sorted(names), sorted(with_threats)):
                raise ResultProblem(f"{path}: its radars ({', '.join(radars) or 'none'}) are "
                                    f"not the scenario's ({', '.join(names) or 'none'}); is "
                                    "it another scenario's result?")
            wanted = expected_columns(scenario, radars)
            missing = [c for c in wanted if c not in header]
            raise ResultProblem(f"{path}: not a radarplan trajectory of this scenario ("
                                + (f"no column {missing[0]}" if missing else
                                   "its columns are not the writer's") + ")")
    if len(rows) < 2:
        raise ResultProblem(f"{path}: not a radarplan trajectory (fewer than 2 rows)")
    for n, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise ResultProblem(f"{path}:{n}: row incomplete (is the file truncated?)")
    cols = {}
    for j, name in enumerate(header):
        values = [r[j] for r in rows]
        if name in TEXT_COLUMNS:
            cols[name] = np.array(values)
            continue
        try:
            column = np.array(values, dtype=float)
        except ValueError:
            bad = next(i for i, v in enumerate(values) if not _is_number(v))
            raise ResultProblem(f"{path}:{bad + 2}: column {name}: not a number") from None
        if not np.isfinite(column).all():
            bad = int(np.flatnonzero(~np.isfinite(column))[0])
            raise ResultProblem(f"{path}:{bad + 2}: column {name}: not a finite number")
        cols[name] = column
    # Equal times occur where a phase ends and the next begins on the same 0.1 s tick.
    if np.any(np.diff(cols["time_s"]) < 0):
        raise ResultProblem(f"{path}: time_s goes backwards")
    if scenario is not None:
        _check_meaning(cols, path, len(scenario.route.points()) - 1)
    return Trajectory(cols, radars)


# What any flight of any aircraft the schema admits stays within: values past these are
# no trajectory this tool wrote, whatever its verdict said of it.
PLAUSIBLE = {"x_km": (-2e4, 2e4), "y_km": (-2e4, 2e4), "h_m": (-1e3, 1e5),
             "v_mps": (1e-3, 1e4), "gamma_deg": (-90.0, 90.0), "n_x_g": (-100.0, 100.0),
             "n_y_g": (-100.0, 100.0), "n_h_g": (-100.0, 100.0), "pd_network": (0.0, 1.0),
             "fuel_kg": (0.0, 1e9), "distance_km": (0.0, 1e9)}


def _check_meaning(cols: dict, path: Path, legs: int) -> None:
    from radarplan.inputs.scenario import PhaseKind

    kinds = {k.value for k in PhaseKind}
    bad = np.flatnonzero(~np.isin(cols["phase_kind"], list(kinds)))
    if bad.size:
        raise ResultProblem(f"{path}:{bad[0] + 2}: column phase_kind: not one of "
                            f"{', '.join(sorted(kinds))}")
    leg = cols["leg"]
    bad = np.flatnonzero((leg != np.round(leg)) | (leg < 1) | (leg > legs))
    if bad.size:
        raise ResultProblem(f"{path}:{bad[0] + 2}: column leg: not a leg of the route "
                            f"(1 to {legs})")
    for name, (lo, hi) in PLAUSIBLE.items():
        bad = np.flatnonzero((cols[name] < lo) | (cols[name] > hi))
        if bad.size:
            raise ResultProblem(f"{path}:{bad[0] + 2}: column {name}: {cols[name][bad[0]]:g} "
                                f"lies outside {lo:g}..{hi:g}")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def start_time(summary: dict | None, given: str | None):
    """The take-off time (UTC) from ``--start-utc`` or the summary's ``created_utc``."""
    from datetime import UTC, datetime

    when = given or str((summary or {}).get("created_utc") or "2000-01-01T00:00:00+00:00")
    try:
        start = datetime.fromisoformat(when.replace("Z", "+00:00"))
        start = start.replace(tzinfo=UTC) if start.tzinfo is None else start.astimezone(UTC)
        # A time whose later samples the date type cannot hold is no take-off time.
        if start.year > 9000:
            raise OverflowError
    except (ValueError, OverflowError, OSError):
        source = "--start-utc" if given else "summary.json: created_utc"
        raise ResultProblem(f"{source}: not an ISO 8601 time the tool can use") from None
    return start


__all__ = ["OpenedResult", "ResultProblem", "Trajectory", "open_result", "parse_trajectory",
           "read_summary", "start_time"]
