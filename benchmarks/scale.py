"""How planning grows with route length and radar count: long transits, generated.

    python benchmarks/scale.py                          # make bench-scale
    python benchmarks/scale.py --lengths 200 600 --seeds 1

Each case is a transit of L km with a waypoint every WAYPOINT_EVERY_KM (zigzagging
ZIGZAG_KM off the axis) past radars of mixed strength (12-45 km at -20 dBsm, Pd 0.2) placed
15-80 km off the axis at RADARS_PER_KM along it (or --radars), drawn with seeds nobody
tuned the planner on.  Each is solved by `radarplan solve` within a counted budget; the
independent grid check of benchmarks/corpus.py says whether a never-exposed route exists
and how long it is.  Written to benchmarks/scale.json.
"""

from __future__ import annotations

import argparse
import json
import runpy
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
WAYPOINT_EVERY_KM = 250.0
ZIGZAG_KM = 30.0
RADARS_PER_KM = 10 / 600   # the 600 km case had ten
SEED_BASE = 9100           # the scale cases' own seeds: never the corpus's tuning seed


def transit(length_km: float, n_radars: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    corpus = runpy.run_path(str(ROOT / "benchmarks" / "corpus.py"))
    half = length_km / 2
    n_legs = max(1, round(length_km / WAYPOINT_EVERY_KM))
    xs = np.linspace(-half, half, n_legs + 1)
    waypoints = [{"name": f"W{k}", "x_km": round(float(x), 2),
                  "y_km": ZIGZAG_KM if k % 2 else -ZIGZAG_KM}
                 for k, x in enumerate(xs[1:-1], start=1)]
    route = {"start": {"name": "A", "x_km": -half, "y_km": 0, "altitude_m": 1000},
             "waypoints": waypoints, "end": {"name": "B", "x_km": half, "y_km": 0}}
    radars = [corpus["_radar"](rng, f"R{i + 1}", rng.uniform(-half + 10, half - 10),
                               rng.choice([-1, 1]) * rng.uniform(15, 80))
              for i in range(n_radars)]
    return {"name": f"transit-{int(length_km)}km-{n_radars}r-{seed}",
            "description": f"a {length_km:g} km transit past {n_radars} radars (seed {seed})",
            "radars": radars, "route": route, "objective": {"preset": "integrated"}}


def _solve(path: Path, out: Path, budget_s: float) -> dict:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "radarplan", "solve", str(path), "-o",
                           str(out), "--no-plots", "--quiet", "--set",
                           f"solver.planning_budget_s={budget_s}"],
                          cwd=ROOT, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    row = {"exit": done.returncode, "wall_s": round(wall, 1)}
    summary = out / "summary.json"
    if done.returncode in (0, 3) and summary.exists():
        data = json.loads(summary.read_text())
        stages = data["solver"]["stages"]
        row.update(verdict=data["verdict"]["verdict"],
                   objective=data["objective"]["value"],
                   distance_km=round(data["flight"]["distance_km"], 1),
                   work_s=round(data["solver"]["work_s"], 1),
                   iterations=data["solver"]["iterations"],
                   largest_nlp=max((s.get("kkt_nonzeros", 0) for s in stages), default=0),
                   phases=len(data["schedule"]["phases"]))
    else:
        row.update(verdict="none", said=(done.stdout + done.stderr).strip().splitlines()[-1:])
    return row


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", type=float, nargs="+", default=[200, 400, 600, 1000, 1500])
    ap.add_argument("--radars", type=int, default=None, help="the same count for every length")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--budget-s", type=float, default=600.0)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "scale")
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "scale.json")
    args = ap.parse_args(argv)
    corpus = runpy.run_path(str(ROOT / "benchmarks" / "corpus.py"))
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for length in args.lengths:
        n = args.radars or max(1, round(RADARS_PER_KM * length))
        for j in range(args.seeds):
            scenario = transit(length, n, SEED_BASE + j)
            path = args.out / f"{scenario['name']}.yaml"
            path.write_text(yaml.safe_dump(scenario, sort_keys=False))
            bound = corpus["grid_bound_km"](scenario, None)
            row = {"length_km": length, "radars": n, "seed": SEED_BASE + j,
                   "grid_bound_km": None if bound is None else round(bound, 1),
                   **_solve(path, args.out / scenario["name"], args.budget_s)}
            rows.append(row)
            print(json.dumps(row), flush=True)
    result = {"budget_s": args.budget_s, "rows": rows}
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
