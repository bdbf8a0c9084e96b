"""Plan outputs: trajectory.csv and summary.json, written atomically."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np

from radarplan import __version__, objective
from radarplan.planner.pipeline import Plan
from radarplan.verify import Track

CSV_RATE_HZ = 10.0


def csv_columns(radar_names: list[str]) -> list[str]:
    base = ["time_s", "phase", "phase_kind", "leg", "x_km", "y_km", "h_m", "v_mps",
            "heading_deg", "gamma_deg", "n_x", "n_y", "n_h", "pd_network"]
    for name in radar_names:
        base += [f"pd_{name}", f"rcs_dbsm_{name}", f"azimuth_deg_{name}"]
    return base + ["fuel_kg", "distance_km"]


def _rows(plan: Plan):
    track: Track = plan.track
    names = plan.schedule.names()
    keep = _csv_samples(track.t, [p.t0 for p in plan.phases] + [plan.phases[-1].tf])
    for i in keep:
        k = int(track.phase_index[i])
        x = track.x[:, i]
        row = [f"{track.t[i]:.3f}", names[k], plan.phases[k].kind, plan.phases[k].leg + 1,
               f"{x[0] / 1e3:.6f}", f"{x[1] / 1e3:.6f}", f"{x[2]:.3f}", f"{x[3]:.4f}",
               f"{np.degrees(x[4]):.5f}", f"{np.degrees(x[5]):.5f}",
               *(f"{v:.5f}" for v in track.u[:, i]), f"{track.pd_network[i]:.6g}"]
        for r in range(track.pd.shape[0]):
            row += [f"{track.pd[r, i]:.6g}", f"{track.rcs_dbsm[r, i]:.4f}",
                    f"{track.azimuth_deg[r, i]:.4f}"]
        row += [f"{track.fuel_kg[i]:.4f}", f"{track.distance_m[i] / 1e3:.5f}"]
        yield row


def _csv_samples(t: np.ndarray, marks: list[float]) -> np.ndarray:
    on_clock = np.isclose(np.round(t * CSV_RATE_HZ), t * CSV_RATE_HZ, atol=1e-6)
    on_mark = np.isin(t, marks)
    return np.flatnonzero(on_clock | on_mark)


def summary(plan: Plan, scenario_path: Path) -> dict:
    track = plan.track
    names = plan.schedule.names()
    return {
        "scenario": {"name": plan.scenario.name, "file": str(scenario_path),
                     "sha256": hashlib.sha256(scenario_path.read_bytes()).hexdigest()},
        "radar_rules": plan.rules,
        "objective": {
            "value": plan.result.objective, "weights": dict(plan.weights),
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
        },
        "continuation": plan.continuation,
        "solver": {
            "stages": [vars(s) for s in plan.stages],
            "wall_s": float(sum(s.wall_s for s in plan.stages)),
            "ipopt_s": float(sum(s.ipopt_s for s in plan.stages)),
            "iterations": int(sum(s.iterations for s in plan.stages)),
        },
        "versions": _versions(),
    }


def _versions() -> dict:
    out = {"radarplan": __version__}
    for pkg in ("casadi", "numpy", "scipy", "pydantic"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def write_outputs(plan: Plan, out_dir: Path, summary_data: dict, extra=None) -> list[Path]:
    """Write every output into a scratch folder beside ``out_dir``, then move them in.

    A failure while writing leaves ``out_dir`` as it was: no half-written file.
    ``extra(scratch_dir)`` may add more files (the figures) before the move.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    scratch = Path(tempfile.mkdtemp(prefix=".radarplan-", dir=out_dir))
    try:
        with (scratch / "trajectory.csv").open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(csv_columns([r.name for r in plan.scenario.radars]))
            writer.writerows(_rows(plan))
        # The summary vouches for the trajectory beside it (plot refuses a changed one).
        digest = hashlib.sha256((scratch / "trajectory.csv").read_bytes()).hexdigest()
        summary_data = {**summary_data, "files": {"trajectory.csv": {"sha256": digest}}}
        (scratch / "summary.json").write_text(json.dumps(summary_data, indent=2, default=float))
        if extra is not None:
            extra(scratch)
        written = []
        for f in sorted(scratch.iterdir()):
            target = out_dir / f.name
            os.replace(f, target)
            written.append(target)
        return written
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
