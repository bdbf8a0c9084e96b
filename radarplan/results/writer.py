"""Plan outputs: one result folder, switched in whole.

A result folder holds trajectory.csv, summary.json, scenario.resolved.yaml (the scenario
as planned: defaults filled, --set applied, an RCS table inlined) and the figures.  It is
written beside its target and renamed into place, under a lock that a second run into the
same folder fails on; a folder holding anything radarplan did not write is never replaced.
"""

from __future__ import annotations

import csv
import hashlib
import os
import platform
import re
import shutil
import tempfile
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np
import yaml

from radarplan import __version__
from radarplan.common.files import json_text, sha256_file
from radarplan.inputs import objective
from radarplan.inputs.dem_file import write_ascii_grid
from radarplan.inputs.scenario import Scenario, TableRcsSpec
from radarplan.planning.stages.pipeline import Plan
from radarplan.planning.verify import Track

CSV_RATE_HZ = 10.0
SCHEMA_VERSION = 2   # of summary.json; 2: named objective terms, inputs, files, overrides
# The DEM as planned on, in the scenario's frame, beside the resolved scenario.
TERRAIN_FILE = "terrain.asc"
RESULT_FILES = ("trajectory.csv", "summary.json", "scenario.resolved.yaml", TERRAIN_FILE,
                "replans.csv")
FIGURE_SUFFIXES = (".png", ".svg", ".pdf", ".html")


class OutputError(Exception):
    """The result folder cannot be claimed or written."""


def csv_columns(radar_names: list[str], geodetic: bool = False,
                terrain: bool = False) -> list[str]:
    base = ["time_s", "phase", "phase_kind", "leg", "x_km", "y_km",
            *(["lat_deg", "lon_deg"] if geodetic else []), "h_m", *(["agl_m"] if terrain else []),
            "v_mps", "heading_deg", "gamma_deg", "n_x_g", "n_y_g", "n_h_g", "pd_network"]
    for name in radar_names:
        base += [f"pd_{name}", f"rcs_dbsm_{name}", f"azimuth_deg_{name}"]
    return base + ["fuel_kg", "distance_km"]


def write_trajectory(plan: Plan, fh) -> None:
    """trajectory.csv's header and rows into an open text stream."""
    writer = csv.writer(fh)
    s = plan.scenario
    writer.writerow(csv_columns([r.name for r in plan.world.radars], s.origin is not None,
                                s.world.terrain is not None))
    writer.writerows(trajectory_rows(plan))


def trajectory_rows(plan: Plan):
    """The rows of trajectory.csv, formatted, on its uniform clock."""
    track: Track = plan.track
    names = plan.schedule.names()
    samples = _csv_samples(track.t)
    xs = track.x[:, samples]
    s = plan.scenario
    lat = lon = agl = None
    if s.origin is not None:
        lat, lon = s.origin.frame().to_geodetic(xs[0], xs[1])
    if plan.world.terrain is not None:
        agl = xs[2] - plan.world.ground_m(xs[0], xs[1])
    for n, i in enumerate(samples):
        k = int(track.phase_index[i])
        x = track.x[:, i]
        row = [f"{track.t[i]:.1f}", names[k], plan.phases[k].kind, plan.phases[k].leg + 1,
               f"{x[0] / 1e3:.6f}", f"{x[1] / 1e3:.6f}",
               *([f"{lat[n]:.8f}", f"{lon[n]:.8f}"] if lat is not None else []), f"{x[2]:.3f}",
               *([f"{agl[n]:.3f}"] if agl is not None else []), f"{x[3]:.4f}",
               f"{np.degrees(x[4]):.5f}", f"{np.degrees(x[5]):.5f}",
               *(f"{v:.5f}" for v in track.u[:, i]), f"{track.pd_network[i]:.6g}"]
        for r in range(track.pd.shape[0]):
            row += [f"{track.pd[r, i]:.6g}", f"{track.rcs_dbsm[r, i]:.4f}",
                    f"{track.azimuth_deg[r, i]:.4f}"]
        row += [f"{track.fuel_kg[i]:.4f}", f"{track.distance_m[i] / 1e3:.5f}"]
        yield row


def _csv_samples(t: np.ndarray) -> np.ndarray:
    """The samples on the uniform CSV clock (every 1/CSV_RATE_HZ s from the start)."""
    ticks = (t - t[0]) * CSV_RATE_HZ
    return np.flatnonzero(np.isclose(np.round(ticks), ticks, atol=1e-6))


def inputs_record(scenario_path: Path, scenario: Scenario, text: str | None = None) -> dict:
    """Every input file by name with the SHA-256 of the bytes the loader read (``text``:
    a scenario given as text, not read from ``scenario_path``)."""
    digest = _sha256(scenario_path) if text is None else \
        hashlib.sha256(text.encode()).hexdigest()
    inputs = {"scenario": {"file": str(scenario_path), "sha256": digest}}
    rcs = scenario.uav.rcs
    if isinstance(rcs, TableRcsSpec) and rcs.file is not None:
        inputs["rcs_table"] = {"file": rcs.file, "sha256": rcs.sha256}
    terrain = scenario.world.terrain
    if terrain is not None:
        inputs["terrain"] = {"file": terrain.file, "sha256": terrain.sha256}
    return inputs


def summary(plan: Plan, scenario_path: Path, overrides: list[str] | None = None,
            text: str | None = None) -> dict:
    track = plan.track
    names = plan.schedule.names()
    inputs = inputs_record(scenario_path, plan.scenario, text)
    return {
        "schema_version": SCHEMA_VERSION,
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "scenario": {"name": plan.scenario.name, "file": str(scenario_path),
                     "sha256": inputs["scenario"]["sha256"], "resolved": "scenario.resolved.yaml"},
        "inputs": inputs,
        "overrides": list(overrides or []),
        "radar_rules": plan.rules,
        "objective": {
            "value": None if plan.result is None else plan.result.objective,
            "weights": dict(plan.weights),
            "terms": objective.measure_all(track),
        },
        "flight": {"time_s": float(track.t[-1] - track.t[0]),
                   "distance_km": float(track.distance_m[-1] / 1e3),
                   "fuel_kg": float(track.fuel_kg[-1])},
        "verdict": plan.verdict.summary(),
        "schedule": {
            "chosen": plan.schedule.describe(),
            "exposure_phases": plan.schedule.exposures(),
            "phases": [{"name": n, "kind": p.kind, "leg": p.leg + 1, "t0_s": p.t0, "tf_s": p.tf}
                       for n, p in zip(names, plan.phases, strict=True)],
            "candidates": [vars(c) for c in plan.candidates],
            "corridors": [vars(c) for c in plan.corridors],
        },
        "continuation": plan.continuation,
        "solver": {
            "stages": [vars(s) for s in plan.stages],
            "wall_s": float(sum(s.wall_s for s in plan.stages)),
            "ipopt_s": float(sum(s.ipopt_s for s in plan.stages)),
            "iterations": int(sum(s.iterations for s in plan.stages)),
            # The counted budget spent, in reference seconds (docs/planner.md, "Budget"),
            # and what stopped the run if the wall clock did (then machine-dependent).
            "work_s": float(plan.work_s),
            "stopped_by": plan.stopped_by or None,
        },
        "versions": versions(),
    }


def resolved_scenario(scenario: Scenario) -> dict:
    """The scenario as planned, every default filled and an RCS table inlined: a result
    folder re-plots and re-plans from it alone."""
    data = scenario.model_dump(mode="json")
    rcs = scenario.uav.rcs
    if isinstance(rcs, TableRcsSpec):
        data["uav"]["rcs"] = {"model": "table", "azimuth_deg": list(rcs.table[0]),
                              "rcs_dbsm": list(rcs.table[1])}
    if scenario.world.terrain is not None:
        data["world"]["terrain"] = {"file": TERRAIN_FILE}
    data["radar_files"] = []   # their radars are in radars, read once
    # Places given as lat/lon are kept as the x/y they became (exact; the origin stays).
    for item in [*data["radars"], *data["threats"], data["route"]["start"],
                 *data["route"]["waypoints"], data["route"]["end"]]:
        for key in ("lat_deg", "lon_deg"):
            item.pop(key, None)
    return data


def _sha256(path: Path) -> str:
    return sha256_file(path)


def versions() -> dict:
    """Python, IPOPT and every runtime dependency, from the installed packages' metadata."""
    out = {"python": platform.python_version(), "radarplan": __version__,
           "ipopt": _ipopt_version()}
    try:
        requires = metadata.requires("radarplan") or []
    except metadata.PackageNotFoundError:
        requires = []
    for req in requires:
        if "extra ==" in req:
            continue
        name = re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0]
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def _ipopt_version() -> str:
    """The IPOPT bundled with CasADi: the wheel names its library libipopt.so.X.Y.Z."""
    import casadi

    for lib in sorted(Path(casadi.__file__).parent.glob("libipopt.*")):
        found = re.search(r"(\d+\.\d+\.\d+)", lib.name)
        if found:
            return found.group(1)
    return "unknown"


def claim(out_dir: Path):
    """Lock ``out_dir`` for this run and check it may be replaced; returns the lock (keep
    it open until the result is written).  Leftovers of a killed run are cleaned up."""
    import fcntl

    if out_dir.exists() and not out_dir.is_dir():
        raise OutputError(f"{out_dir}: exists and is not a directory")
    parent = out_dir.parent
    parent.mkdir(parents=True, exist_ok=True)
    lock = (parent / f".{out_dir.name}.radarplan-lock").open("a")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        lock.close()
        raise OutputError(f"{out_dir}: another radarplan run is writing this result "
                          "folder now") from None
    for stale in parent.glob(f".{out_dir.name}.radarplan-*"):
        if stale.name.endswith("-old") and not out_dir.exists():
            os.replace(stale, out_dir)   # killed between the two renames: put it back
        elif stale.is_dir():
            shutil.rmtree(stale, ignore_errors=True)
    if out_dir.exists():
        foreign = [p.name for p in out_dir.iterdir() if not _ours(p)]
        if foreign:
            lock.close()
            raise OutputError(f"{out_dir}: holds files radarplan did not write "
                              f"({', '.join(sorted(foreign)[:3])}); a result folder is "
                              "replaced whole, so name a new or empty folder")
    return lock


def _ours(path: Path) -> bool:
    return path.is_file() and (path.name in RESULT_FILES or path.suffix in FIGURE_SUFFIXES)


def write_outputs(plan: Plan, out_dir: Path, summary_data: dict, extra=None) -> list[Path]:
    """Write the whole result into a folder beside ``out_dir``, then rename it into place.

    A failure or a kill while writing leaves ``out_dir`` as it was; ``extra(folder)`` may
    add files (the figures) before the switch.  Call ``claim`` first.
    """
    parent = out_dir.parent
    parent.mkdir(parents=True, exist_ok=True)
    new = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.radarplan-new-", dir=parent))
    old = parent / f".{out_dir.name}.radarplan-{os.getpid()}-old"
    try:
        with (new / "trajectory.csv").open("w", newline="") as fh:
            write_trajectory(plan, fh)
        if plan.world.terrain is not None:
            write_ascii_grid(plan.world.terrain, new / TERRAIN_FILE)
        (new / "scenario.resolved.yaml").write_text(
            "# The scenario as planned (defaults filled, overrides applied); radarplan plot "
            "and replan read it.\n" + yaml.safe_dump(resolved_scenario(plan.scenario),
                                                      sort_keys=False))
        # The summary vouches for the files beside it (plot refuses a changed one).
        files = {name: {"sha256": _sha256(new / name)}
                 for name in ("trajectory.csv", "scenario.resolved.yaml", TERRAIN_FILE)
                 if (new / name).exists()}
        summary_data = {**summary_data, "files": files}
        (new / "summary.json").write_text(json_text(summary_data))
        if extra is not None:
            extra(new)
        if out_dir.exists():
            os.replace(out_dir, old)
        os.replace(new, out_dir)
        return sorted(out_dir.iterdir())
    finally:
        shutil.rmtree(new, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)


def write_result(plan: Plan, out_dir: Path, summary_data: dict, extra=None) -> list[Path]:
    """``claim`` then ``write_outputs``: the result folder of one finished plan."""
    lock = claim(out_dir)
    try:
        return write_outputs(plan, out_dir, summary_data, extra)
    finally:
        lock.close()
