"""A seeded corpus of scenarios nobody tuned for, solved as a user would, tabulated.

    python benchmarks/corpus.py --count 40 --budget-s 180 --jobs 1   # make corpus

One scenario at a time by default: a route of several legs is planned in two processes
(the whole route, and leg by leg beside it), so two scenarios at once on two cores take
longer each (the budget counts work, so the verdicts stay the same).
    python benchmarks/corpus.py --count 6 --budget-s 60 --only-write   # scenarios only
    python benchmarks/corpus.py --count 112 --kinds all --seed 7077 --budget-s 120 --held-out

Kinds (cycled, then varied by the seed): random layouts of 1-20 radars of mixed strength
beside a transit; multi-target loops back to base; fences across the route with and
without a gap; targets near coverage; arrival deadlines; measured-shape RCS tables (loud
beams with a narrow spike, nose-low, several spikes, no clean quiet sector); low
altitude ceilings; with ``--kinds all`` also long transits (500-1500 km past 10-40
radars), loops over 3-5 targets, and sites on the globe behind the 4/3 Earth's horizon.
Each scenario gets an independent verdict on winnability: the shortest route on a 1 km
grid that stays out of the network's p_low coverage at the quietest aspect and the most
favourable allowed altitude, by its own radar equation and Dijkstra (not the planner's
code). Where such a route exists the scenario is winnable by construction. Every
scenario is then solved by `radarplan batch` within the budget; the table
(docs/robustness.md, benchmarks/corpus.json) says verdict, wall time, distance against
the grid route (16 directions on 1 km cells: a few per cent over the continuous shortest
route, tested against the tangent-arc-tangent detour round one disc), and what failed.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

ROOT = Path(__file__).resolve().parent.parent
KINDS = ("layout", "loop", "fence_gap", "fence_closed", "near_target", "deadline",
         "table_beam", "table_nose_low", "table_spikes", "table_no_quiet", "low_ceiling")
# Kinds the first corpus lacked: long transits past many radars, loops over several
# targets, sites given on the globe where the 4/3 Earth's horizon hides a low flight.
# ``--kinds all`` cycles through both sets; ``classic`` (the default) is the first set
# alone, which reproduces the table its seed was reported with.
NEW_KINDS = ("long_transit", "targets_loop", "horizon")
KIND_SETS = {"classic": KINDS, "all": KINDS + NEW_KINDS}
# A place near nothing in particular for the globe-placed kind (the frame is local anyway).
HORIZON_ORIGIN = {"lat_deg": 46.0, "lon_deg": 8.0}


def _radar(rng, name, x, y, strength=None):
    return {"name": name, "x_km": round(float(x), 2), "y_km": round(float(y), 2),
            "detection": {"range_km": round(float(strength or rng.uniform(12, 45)), 2),
                          "rcs_dbsm": -20, "pd": 0.2}}


def _table(kind: str) -> list[tuple[float, float]]:
    az = np.arange(0, 361, 5.0)
    d = np.radians(az)
    if kind == "table_beam":        # quiet nose -25, beams 12 dB louder, +18 spike at 90/270
        level = -25 + 12 * np.sin(d) ** 2 + 18 * np.exp(-((np.abs(np.sin(d)) - 1) / 0.01) ** 2)
    elif kind == "table_nose_low":  # nose and tail quiet, a broad loud side
        level = -28 + 10 * np.abs(np.sin(d)) ** 0.5
    elif kind == "table_spikes":    # several narrow spikes on a flat -22 dBsm
        level = -22 + sum(20 * np.exp(-((np.degrees(np.arccos(np.cos(d - np.radians(c))))
                                         / 3.0) ** 2)) for c in (30, 100, 200, 250, 320))
    else:                           # no clean quiet sector: everywhere within 6 dB of -15
        level = -15 + 3 * np.cos(3 * d) + 3 * np.sin(5 * d)
    level[-1] = level[0]
    return [(float(a), round(float(v), 3)) for a, v in zip(az, level, strict=True)]


def make(kind: str, k: int, rng: np.random.Generator) -> tuple[dict, list | None]:
    length = float(rng.uniform(150, 300))
    route = {"start": {"name": "A", "x_km": -length / 2, "y_km": 0, "altitude_m": 1000},
             "end": {"name": "B", "x_km": length / 2, "y_km": 0}}
    radars, table, uav = [], None, {}
    if kind in ("layout", "deadline") or kind.startswith("table") or kind == "low_ceiling":
        for i in range(int(rng.integers(1, 21)) if kind == "layout" else int(rng.integers(2, 6))):
            x = rng.uniform(-length / 2 + 10, length / 2 - 10)
            y = rng.choice([-1, 1]) * rng.uniform(15, 80)
            radars.append(_radar(rng, f"R{i + 1}", x, y))
    elif kind == "loop":
        route = {"start": {"name": "base", "x_km": 0, "y_km": 0, "altitude_m": 1000},
                 "waypoints": [{"name": "T1", "x_km": 160, "y_km": 40},
                               {"name": "T2", "x_km": 160, "y_km": -60}],
                 "end": {"name": "base", "x_km": 0, "y_km": 0}}
        for i in range(5):
            radars.append(_radar(rng, f"R{i + 1}", rng.uniform(40, 140), rng.uniform(-80, 80),
                                 rng.uniform(10, 40)))
    elif kind in ("fence_gap", "fence_closed"):
        spacing = 40.0 if kind == "fence_gap" else 25.0
        for i, y in enumerate(np.arange(-120, 121, spacing)):
            if kind == "fence_gap" and abs(y) < 1:
                continue
            radars.append(_radar(rng, f"F{i + 1}", 0.0, y + rng.uniform(-3, 3), 18.0))
    elif kind == "near_target":
        route["waypoints"] = [{"name": "T", "x_km": 0, "y_km": 30}]
        radars.append(_radar(rng, "R1", 0.0, 30 + rng.uniform(20, 28), 20.0))
        radars.append(_radar(rng, "R2", rng.uniform(-60, 60), -40.0, 25.0))
    elif kind == "long_transit":
        route, radars = _long_transit(rng)
    elif kind == "targets_loop":
        n = int(rng.integers(3, 6))
        angles = np.sort(rng.uniform(-1.2, 1.2, n))
        targets = [{"name": f"T{i + 1}", "x_km": round(float(r * np.cos(a)), 2),
                    "y_km": round(float(r * np.sin(a)), 2)}
                   for i, (a, r) in enumerate(zip(angles, rng.uniform(80, 180, n), strict=True))]
        route = {"start": {"name": "base", "x_km": 0, "y_km": 0, "altitude_m": 1000},
                 "waypoints": targets, "end": {"name": "base", "x_km": 0, "y_km": 0}}
        for i in range(int(rng.integers(4, 9))):
            radars.append(_radar(rng, f"R{i + 1}", rng.uniform(20, 190), rng.uniform(-150, 150),
                                 rng.uniform(10, 35)))
    elif kind == "horizon":
        # Strong radars whose flat-Earth reach covers the route, on the 4/3 Earth with a
        # low ceiling: the horizon hides much of what the grid check counts as seen.
        uav = {"altitude_max_m": 1500, "altitude_min_m": 100}
        for i in range(int(rng.integers(2, 6))):
            radars.append(_radar(rng, f"R{i + 1}", rng.uniform(-length / 2, length / 2),
                                 rng.choice([-1, 1]) * rng.uniform(40, 90), rng.uniform(60, 110)))
    if kind == "deadline":
        route["end"]["arrival_max_s"] = round(1.25 * length * 1e3 / 232.0, 1)
    if kind == "low_ceiling":
        uav = {"altitude_max_m": 2000, "altitude_min_m": 100}
    if kind.startswith("table"):
        table = _table(kind)
        uav = {"rcs": {"model": "table", "file": f"corpus-{k:02d}-rcs.csv"}}
    scenario = {"name": f"corpus-{k:02d}-{kind}".replace("_", "-"),
                "description": f"generated corpus scenario {k} ({kind})", "radars": radars,
                "route": route, "objective": {"preset": "integrated"}}
    if kind == "horizon":
        scenario["origin"] = dict(HORIZON_ORIGIN)   # planned on the default 4/3 Earth
    if uav:
        scenario["uav"] = uav
    return scenario, table


def _long_transit(rng) -> tuple[dict, list]:
    """500-1500 km with a waypoint every 200-300 km, past 10-40 radars of mixed strength."""
    length = float(rng.uniform(500, 1500))
    n_legs = max(2, round(length / rng.uniform(200, 300)))
    xs = np.linspace(-length / 2, length / 2, n_legs + 1)
    waypoints = [{"name": f"W{k}", "x_km": round(float(x), 2),
                  "y_km": round(float(rng.uniform(-40, 40)), 2)}
                 for k, x in enumerate(xs[1:-1], start=1)]
    route = {"start": {"name": "A", "x_km": round(float(xs[0]), 2), "y_km": 0, "altitude_m": 1000},
             "waypoints": waypoints, "end": {"name": "B", "x_km": round(float(xs[-1]), 2), "y_km": 0}}
    radars = [_radar(rng, f"R{i + 1}", rng.uniform(xs[0] + 10, xs[-1] - 10),
                     rng.choice([-1, 1]) * rng.uniform(15, 90))
              for i in range(int(rng.integers(10, 41)))]
    return route, radars


# -- the independent grid check ---------------------------------------------------------

def _network_pd(xy_m, h_m, radars, rcs_m2, pfa=1e-6):
    miss = np.ones(xy_m.shape[0])
    for r in radars:
        snr0 = math.log(pfa) / math.log(r["detection"]["pd"]) - 1.0
        r0 = r["detection"]["range_km"] * 1e3
        sigma0 = 10 ** (r["detection"]["rcs_dbsm"] / 10)
        r2 = (xy_m[:, 0] - r["x_km"] * 1e3) ** 2 + (xy_m[:, 1] - r["y_km"] * 1e3) ** 2 + h_m ** 2
        snr = snr0 * (r0 * r0 / np.maximum(r2, 1.0)) ** 2 * rcs_m2 / sigma0
        miss *= 1.0 - np.exp(math.log(pfa) / (1.0 + snr))
    return 1.0 - miss


def grid_bound_km(scenario: dict, table, cell_km: float = 1.0) -> float | None:
    """Shortest route on a grid through cells where the network sees the quietest aspect
    with Pd <= p_low at the altitude ceiling (where the radars see least), leg by leg;
    None when some leg has no such route."""
    quiet_dbsm = min(v for _, v in table) if table else -20.0
    h = (scenario.get("uav") or {}).get("altitude_max_m", 6000.0)
    pts = [scenario["route"]["start"], *scenario["route"].get("waypoints", []),
           scenario["route"]["end"]]
    xy = np.array([[p["x_km"], p["y_km"]] for p in pts])
    lo, hi = xy.min(axis=0) - 150, xy.max(axis=0) + 150
    xs, ys = np.arange(lo[0], hi[0] + cell_km, cell_km), np.arange(lo[1], hi[1] + cell_km, cell_km)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    cells = np.column_stack([gx.ravel(), gy.ravel()]) * 1e3
    free = (_network_pd(cells, h, scenario["radars"], 10 ** (quiet_dbsm / 10)) <= 0.2)
    free = free.reshape(gx.shape)
    nx, ny = free.shape
    idx = np.arange(free.size).reshape(free.shape)
    rows, cols, w = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)):
        sx, tx = slice(0, nx - dx), slice(dx, nx)
        sy, ty = (slice(0, ny - dy), slice(dy, ny)) if dy >= 0 else (slice(-dy, ny), slice(0, ny + dy))
        a, b = idx[sx, sy].ravel(), idx[tx, ty].ravel()
        ok = free.ravel()[a] & free.ravel()[b]
        rows.append(a[ok])
        cols.append(b[ok])
        w.append(np.full(int(ok.sum()), cell_km * math.hypot(dx, dy)))
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(free.size, free.size)).tocsr()
    total = 0.0
    for a, b in zip(xy[:-1], xy[1:], strict=True):
        ia = int(np.argmin(np.abs(xs - a[0]))) * ny + int(np.argmin(np.abs(ys - a[1])))
        ib = int(np.argmin(np.abs(xs - b[0]))) * ny + int(np.argmin(np.abs(ys - b[1])))
        dist = dijkstra(graph, directed=False, indices=ia)[ib]
        if not np.isfinite(dist):
            return None
        total += float(dist)
    return total


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=40)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--budget-s", type=float, default=180.0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "corpus")
    ap.add_argument("--only-write", action="store_true")
    ap.add_argument("--kinds", choices=sorted(KIND_SETS), default="classic")
    ap.add_argument("--held-out", action="store_true",
                    help="a set to report, not to tune on: its table is written beside the "
                         "tuning set's (benchmarks/corpus_held_out.json)")
    ap.add_argument("--conditions", default="",
                    help="how the machine was shared meanwhile, said in the table")
    ap.add_argument("--redraw", action="store_true",
                    help="rewrite docs/robustness.md from benchmarks/corpus.json")
    args = ap.parse_args(argv)
    written = ROOT / "benchmarks" / ("corpus_held_out.json" if args.held_out else "corpus.json")
    if args.redraw:
        _write_doc()
        return json.loads(written.read_text())
    rng = np.random.default_rng(args.seed)
    folder = args.out / "scenarios"
    folder.mkdir(parents=True, exist_ok=True)
    bounds = {}
    kinds = KIND_SETS[args.kinds]
    for k in range(args.count):
        kind = kinds[k % len(kinds)]
        scenario, table = make(kind, k, rng)
        path = folder / f"{scenario['name']}.yaml"
        path.write_text(yaml.safe_dump(scenario, sort_keys=False))
        if table:
            with (folder / f"corpus-{k:02d}-rcs.csv").open("w", newline="") as fh:
                csv.writer(fh).writerows([("azimuth_deg", "rcs_dbsm"), *table])
        bounds[path.stem] = (kind, grid_bound_km(scenario, table))
    if args.only_write:
        return {"written": len(bounds)}
    # A scenario with no plan writes no folder: one left from an earlier run must not
    # lend it that run's objective.
    shutil.rmtree(args.out / "runs", ignore_errors=True)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "radarplan", "batch", str(folder), "-o",
                    str(args.out / "runs"), "--jobs", str(args.jobs), "--timeout-s",
                    str(_timeout_s(args.budget_s)), "--set",
                    f"solver.planning_budget_s={args.budget_s}"],
                   cwd=ROOT, check=False)
    rows = []
    # The table names a scenario by its file alone: where --out put it is this machine's.
    where = (f"{folder.resolve()}/", f"{folder}/")
    with (args.out / "runs" / "summary.csv").open() as fh:
        for r in csv.DictReader(fh):
            stem = Path(r["scenario"]).stem
            kind, bound = bounds[stem]
            dist = float(r["distance_km"]) if r["distance_km"] else None
            rows.append({"scenario": stem, "kind": kind, "verdict": r["verdict"],
                         "exit_status": r["exit_status"], "wall_s": float(r["solve_wall_s"]),
                         "distance_km": dist, "grid_bound_km": bound,
                         "winnable_by_grid": bound is not None,
                         **_solved(args.out / "runs" / stem / "summary.json", r["verdict"]),
                         "message": _named(r["message"], where)})
    result = {"seed": args.seed, "kinds": args.kinds, "budget_s": args.budget_s,
              "count": args.count,
              "jobs": args.jobs, "conditions": args.conditions,
              "wall_s": time.perf_counter() - t0, "rows": rows}
    written.write_text(json.dumps(result, indent=2) + "\n")
    _write_doc()
    return result


def _timeout_s(budget_s: float) -> float:
    """The batch's kill timer: past the planner's own wall-clock net, which stops the run
    and says so first (a kill would make the verdict depend on the machine's load)."""
    from radarplan.planning.stages.budget import wall_net

    return wall_net(budget_s) + 60.0


def _solved(summary: Path, verdict: str) -> dict:
    """Objective and IPOPT iterations by stage of a run that wrote its summary."""
    if verdict not in ("won", "lost") or not summary.is_file():
        return {"objective": None, "iterations": None, "work_s": None}
    data = json.loads(summary.read_text())
    by_stage: dict[str, int] = {}
    for stage in data["solver"]["stages"]:
        if stage["iterations"]:
            by_stage[stage["name"]] = by_stage.get(stage["name"], 0) + stage["iterations"]
    return {"objective": data["objective"]["value"], "iterations": by_stage,
            "work_s": data["solver"].get("work_s")}


def _at_a_time(result: dict) -> str:
    said = f", {result['jobs']} at a time" if "jobs" in result else ""
    return f"{said} ({result['conditions']})" if result.get("conditions") else said


def _named(message: str, prefixes: tuple[str, ...]) -> str:
    for prefix in prefixes:
        message = message.replace(prefix, "")
    return message


def _write_doc() -> None:
    """docs/robustness.md: the tuning set's table, then the held-out set's, when run."""
    tuning = json.loads((ROOT / "benchmarks" / "corpus.json").read_text())
    held = ROOT / "benchmarks" / "corpus_held_out.json"
    sets = [("tuning", tuning)]
    if held.is_file():
        sets.append(("held-out", json.loads(held.read_text())))
    lines = ["# Robustness on a generated corpus", "",
             "The tuning set is what the planner's settings were chosen on; the held-out "
             "set is generated with a seed never run while they were, and only reported. "
             "A gap between the two is overfitting.", "",
             "| set | seed | kinds | scenarios | decided | won where the grid finds a "
             "never-exposed route | median counted work (s) | stopped by the wall-clock net |",
             "|---|---|---|---|---|---|---|---|"]
    for name, result in sets:
        lines.append(_side_by_side(name, result))
    lines += ["", *_doc_lines(tuning, "## The tuning set")]
    if len(sets) > 1:
        lines += ["", *_doc_lines(sets[1][1], "## The held-out set")]
    (ROOT / "docs" / "robustness.md").write_text("\n".join(lines) + "\n")


def _netted(r: dict) -> bool:
    """Whether the wall-clock net cut the run short: its verdict is the machine's."""
    return bool(r.get("stopped_by")) or "wall_clock" in (r.get("message") or "")


def _side_by_side(name: str, result: dict) -> str:
    rows = result["rows"]
    decided = sum(r["exit_status"] in ("won", "lost", "no plan") for r in rows)
    winnable = [r for r in rows if r["winnable_by_grid"]]
    won = sum(r["verdict"] == "won" for r in winnable)
    work = [r["work_s"] for r in rows if r.get("work_s") is not None]
    share = f"{100 * won / len(winnable):.0f} %" if winnable else "-"
    median = f"{statistics.median(work):.1f}" if work else "-"
    return (f"| {name} | {result['seed']} | {result.get('kinds', 'classic')} | {len(rows)} | "
            f"{decided} | {won} of {len(winnable)} ({share}) | {median} | "
            f"{sum(_netted(r) for r in rows)} |")


def _doc_lines(result: dict, title: str) -> list[str]:
    rows = result["rows"]
    decided = [r for r in rows if r["exit_status"] in ("won", "lost", "no plan")]
    winnable = [r for r in rows if r["winnable_by_grid"]]
    won_winnable = [r for r in winnable if r["verdict"] == "won"]
    walls = sorted(r["wall_s"] for r in rows)
    median = statistics.median(walls) if walls else float("nan")
    work = sorted(r["work_s"] for r in rows if r.get("work_s") is not None)
    lines = [title, "",
             f"`benchmarks/corpus.py`, seed {result['seed']}, kinds "
             f"{result.get('kinds', 'classic')}: "
             f"{result['count']} scenarios, planning budget {result['budget_s']:g} s each, "
             f"solved by `radarplan batch`{_at_a_time(result)}; JSON in "
             "`benchmarks/corpus.json`. The grid check "
             "is on a flat Earth with antennas at ground level; the scenarios are planned on "
             "the default 4/3 Earth with 10 m antennas, whose horizon only hides more and "
             "whose slant ranges differ by under 0.1 % at these ranges. The grid bound is "
             "the length of the grid's route (1 km cells, 16 headings), which runs up to "
             "2.7 % over the shortest never-exposed route (`benchmarks/exposures.py`): a "
             "plan may come in under it, by more where it has tracks.", "",
             f"- decided within the budget (won, lost with reasons, or no plan with its "
             f"diagnosis): {len(decided)} of {len(rows)}",
             f"- won where the grid check finds a never-exposed route at the quiet aspect: "
             f"{len(won_winnable)} of {len(winnable)}",
             f"- median wall time {median:.1f} s; longest {max(walls, default=0):.1f} s"
             + (f"; median counted work {statistics.median(work):.1f} s (the same on any "
                "machine)" if work else ""), "",
             "| scenario | kind | verdict | wall (s) | objective | distance (km) | grid bound (km) "
             "| IPOPT iterations by stage | what failed |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        dist = "-" if r["distance_km"] is None else f"{r['distance_km']:.1f}"
        bound = "none" if r["grid_bound_km"] is None else f"{r['grid_bound_km']:.1f}"
        why = "" if r["verdict"] == "won" else r["message"].replace("|", "/")[:160]
        objective = "-" if r.get("objective") is None else f"{r['objective']:.4f}"
        iterations = ", ".join(f"{k} {v}" for k, v in (r.get("iterations") or {}).items()) or "-"
        lines.append(f"| {r['scenario']} | {r['kind']} | {r['verdict']} | {r['wall_s']:.1f} | "
                     f"{objective} | {dist} | {bound} | {iterations} | {why} |")
    return lines


if __name__ == "__main__":
    main()
