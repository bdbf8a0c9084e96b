"""The corridor search against corridors chosen by hand, on scenarios designed for it.

Each case is planned with ``solver.corridors: 1`` (the first plan only, as before the
search), with ``solver.corridors: 3``, and with a waypoint placed by hand to force each
alternative corridor (through a waist or a gap, round the end).  Whole ``radarplan solve``
runs; the table gives the verdict, distance, time, fuel, objective and wall time.

A waypoint lengthens the route the objective's terms are normalised by, so every run is
also scored on the scenario's own references (``objective_here``): the time and fuel
terms re-divided by the references without the waypoint, the stealth-Pd term as flown.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from radarplan.inputs.loader import load_scenario
from radarplan.physics.world import build_world
from radarplan.planning.stages.formulation import references

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"
SHORT_EXPOSURE = ["--set", "game.t_search_s=8", "--set", "game.t_resp_s=7"]

# (case, scenario, extra args, [(label, waypoint or None, corridors)])
CASES = [
    ("fence, 45 s exposures: crossing a waist pays", "fence_waist.yaml", [], [
        ("first plan only", None, 1), ("corridor search", None, 3),
        ("by hand: through the R3-R4 waist", {"x_km": 0, "y_km": 20}, 1),
        ("by hand: round the end", {"x_km": 0, "y_km": 100}, 1)]),
    ("fence, 15 s exposures: no waist can be crossed, round is best", "fence_waist.yaml",
     SHORT_EXPOSURE, [
         ("first plan only", None, 1), ("corridor search", None, 3),
         ("by hand: through the R3-R4 waist", {"x_km": 0, "y_km": 20}, 1),
         ("by hand: round the end", {"x_km": 0, "y_km": 100}, 1)]),
    ("a line of radars whose gaps open above 5 km", "radar_line_gap.yaml", [], [
        ("first plan only", None, 1), ("corridor search", None, 3),
        ("by hand: the middle gap at 7 km", {"x_km": 0, "y_km": 0, "altitude_m": 7000}, 1),
        ("by hand: the R3-R4 gap at 7 km", {"x_km": 0, "y_km": 44, "altitude_m": 7000}, 1),
        ("by hand: round the end", {"x_km": 0, "y_km": 95}, 1)]),
    ("Scenario 1", "paper_scenario1.yaml", [], [
        ("first plan only", None, 1), ("corridor search", None, 3)]),
]


def solve(scenario: Path, args: list[str], out: Path) -> dict:
    t0 = time.perf_counter()
    run = subprocess.run([sys.executable, "-m", "radarplan", "solve", str(scenario), "-o",
                          str(out), "--quiet", "--no-plots", *args], capture_output=True,
                         text=True)
    wall = time.perf_counter() - t0
    summary = out / "summary.json"
    if not summary.exists():
        return {"verdict": "none", "wall_s": wall, "exit": run.returncode,
                "message": (run.stdout + run.stderr).strip().splitlines()[-1:]}
    d = json.loads(summary.read_text())
    return {"verdict": d["verdict"]["verdict"], "objective": d["objective"]["value"],
            "weights": d["objective"]["weights"], "terms": d["objective"]["terms"],
            "distance_km": d["flight"]["distance_km"], "time_s": d["flight"]["time_s"],
            "fuel_kg": d["flight"]["fuel_kg"], "exposures": d["verdict"]["exposures"],
            "corridors": d["schedule"].get("corridors", []), "wall_s": wall,
            "exit": run.returncode}


def score(scenario: Path, args: list[str], row: dict) -> float | None:
    """The run's objective with the time and fuel terms on ``scenario``'s references."""
    if row.get("objective") is None:
        return None
    sc = load_scenario(scenario, [a for a in args if a != "--set"])
    refs = references(sc, build_world(sc))
    w, terms = row["weights"], row["terms"]
    return (w["time"] * terms["time_s"] / refs.time_s + w["fuel"] * terms["fuel_kg"] / refs.fuel_kg
            + w["stealth_pd"] * terms["stealth_pd"] / refs.p)


def with_waypoint(scenario: Path, waypoint: dict, folder: Path) -> Path:
    data = yaml.safe_load(scenario.read_text())
    data["route"]["waypoints"] = [{"name": "W", **waypoint}]
    path = folder / f"{scenario.stem}_W.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "corridors.json")
    args = ap.parse_args(argv)
    result = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"), "cases": []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for k, (case, name, extra, runs) in enumerate(CASES):
            rows = []
            for j, (label, waypoint, corridors) in enumerate(runs):
                scenario = SCENARIOS / name
                if waypoint is not None:
                    scenario = with_waypoint(scenario, waypoint, folder)
                row = solve(scenario, [*extra, "--set", f"solver.corridors={corridors}"],
                            folder / f"out{k}_{j}")
                # The temporary folder is this machine's, not the result's.
                if "message" in row:
                    row["message"] = [m.replace(f"{folder}/", "") for m in row["message"]]
                row["objective_here"] = score(SCENARIOS / name, extra, row)
                rows.append({"label": label, **row})
                print(f"{case} | {label}: {row['verdict']} "
                      f"{row.get('distance_km', float('nan')):.1f} km "
                      f"{row.get('objective_here') or float('nan'):.4f} {row['wall_s']:.0f} s",
                      flush=True)
            result["cases"].append({"case": case, "scenario": name, "args": extra,
                                    "runs": rows})
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
