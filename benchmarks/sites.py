"""Many radar sites: a scenario with a ``radar_files`` CSV of 1 000 to 100 000 sites.

Scenario 1's route and radars on the default 4/3 Earth (site lists come with geography,
and with a horizon: on the paper's flat Earth a 60 km radar at the aircraft's loudest
aspect still adds 1e-6 to the Pd 1 000 km away, and is rightly kept), with sites scattered
over a 20 000 km square, none within 700 km of the origin (beyond the horizon of every
point the route may fly), plus, for the largest file, twenty sites 60-90 km off the route
that must be kept.  Timed: the loader (parse, check and prune,
in process, median of three) and the whole ``radarplan validate`` command (interpreter
start, imports and the proofs included, median of three).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from radarplan.inputs.loader import load_scenario  # noqa: E402
from radarplan.physics.reach import prune_sites  # noqa: E402

SCENARIO = ROOT / "scenarios" / "paper_scenario1.yaml"
SIZES = (1_000, 10_000, 100_000)
NEAR = 20
REPEATS = 3


def site_rows(n: int, near: int, seed: int = 7) -> str:
    rng = np.random.default_rng(seed)
    rows = ["name,x_km,y_km,range_km,rcs_dbsm,pd"]
    while len(rows) <= n - near:
        x, y = rng.uniform(-10_000.0, 10_000.0, 2)
        if max(abs(x), abs(y)) >= 700.0:
            rows.append(f"F{len(rows)},{x:.3f},{y:.3f},{rng.uniform(10, 60):.2f},-20,0.2")
    for k in range(near):
        # Within 10-30 km of the line A-B: these see the route.
        x, side = rng.uniform(-80.0, 80.0), rng.choice([-1.0, 1.0]) * rng.uniform(60.0, 90.0)
        rows.append(f"N{k},{x:.3f},{side:.3f},20,-20,0.2")
    return "\n".join(rows) + "\n"


def case(folder: Path, n: int, near: int) -> dict:
    (folder / "sites.csv").write_text(site_rows(n, near))
    scenario = folder / "scenario.yaml"
    text = SCENARIO.read_text().replace("world: {earth: flat}", "")
    scenario.write_text(text + "\nradar_files:\n  - {file: sites.csv}\n")
    load_s = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        loaded = load_scenario(scenario, prune_sites=prune_sites)
        load_s.append(time.perf_counter() - t0)
    command_s = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        run = subprocess.run([sys.executable, "-m", "radarplan", "validate", str(scenario)],
                             capture_output=True, text=True)
        command_s.append(time.perf_counter() - t0)
    return {"sites": n, "near_route": near, "radars_kept": len(loaded.radars),
            "file_mb": round((folder / "sites.csv").stat().st_size / 1e6, 2),
            "load_s": {"median": statistics.median(load_s), "min": min(load_s),
                       "max": max(load_s)},
            "validate_s": {"median": statistics.median(command_s), "min": min(command_s),
                           "max": max(command_s)},
            "validate_exit": run.returncode, "notes": loaded.notes}


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "sites.json")
    args = parser.parse_args(argv)
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.sizes:
            near = NEAR if n == max(args.sizes) else 0
            row = case(Path(tmp), n, near)
            results.append(row)
            print(f"{n:>7} sites ({row['file_mb']} MB): kept {row['radars_kept']}, load "
                  f"{row['load_s']['median']:.2f} s, validate {row['validate_s']['median']:.2f}"
                  f" s (exit {row['validate_exit']})")
    args.out.write_text(json.dumps(results, indent=1) + "\n")
    return results


if __name__ == "__main__":
    main()
