"""How much ground a track may save: the shortest route against the longest track allowed.

The corridor search (``planner.route_search``) on one layer at the start's altitude and a
fine cell, timed at top speed with no cost for a track, so its cost is the route's
length: once with no track allowed (never exposed, as the corpus benchmark's grid
bound), then with each longest track in ``--tracks-s`` (t_loss between tracks as the
scenario says). The scenario's own t_exposure is the row that counts; the longer ones
say how long a track a shorter route would need.  ``--fine-cell-m`` repeats the first
two rows on a finer cell.

A grid route is not the shortest: its 16 headings make a straight line up to 2.7 % longer.
So the never-exposed route is also pulled taut (``taut_km``): each node joined to the
last of the nodes after it that straight segments reach, one after another, with the
network's Pd at the quiet aspect, computed here from the radar equation
(``corpus._network_pd``, antennas at ground level on a flat Earth), at most p_low every
100 m.  That route is flyable never
exposed (turns aside), so its length is an upper bound on the shortest one and the
grid's is a looser one.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from corpus import _network_pd

from radarplan.inputs.loader import load_scenario
from radarplan.inputs.scenario import Scenario
from radarplan.physics.world import build_world
from radarplan.planning.stages.corridor import grid_of, start_node
from radarplan.planning.stages.route_search import Rules, corridors

ROOT = Path(__file__).resolve().parent.parent


def shortest(scenario_path: Path, cell_m: float, tracks_s: list[float],
             overrides: list[str]) -> dict:
    scenario = load_scenario(scenario_path, overrides)
    world = build_world(scenario)
    grid = grid_of(scenario, world, cell_m)
    points, start = list(np.array(scenario.route.points_m())), start_node(grid, scenario)
    u, game = scenario.uav, scenario.game
    rows = []
    for track_s in [0.0, *(tracks_s or [game.t_exposure_s])]:
        rules = Rules(track_s, game.t_loss_s, u.speed_max_mps, u.speed_max_mps)
        t0 = time.perf_counter()
        found = corridors(grid, points, start, game.p_low, game.p_high, rules, 1)
        row = {"longest_track_s": track_s, "search_s": round(time.perf_counter() - t0, 1)}
        if found:
            c = found[0]
            if track_s == 0.0:
                row["taut_km"] = round(taut_km(scenario, grid, c.nodes, points), 2)
            row |= {"length_km": round(c.length_m / 1e3, 2), "tracks": c.exposures,
                    "longest_track_flown_s": round(max((b - a for a, b in c.tracks),
                                                       default=0.0), 1)}
        rows.append(row)
        print(f"{scenario_path.name} cell {cell_m:.0f} m, tracks <= {track_s:.0f} s: "
              f"{row.get('length_km', 'no route')} km, {row.get('tracks', 0)} tracks, "
              f"{row['search_s']} s", flush=True)
    return {"scenario": scenario_path.name, "overrides": overrides, "cell_m": cell_m,
            "t_exposure_s": game.t_exposure_s, "rows": rows}


def taut_km(scenario: Scenario, grid, nodes: list[int], points: list,
            step_m: float = 100.0) -> float:
    """The never-exposed grid route ``nodes`` pulled taut leg by leg (see the module)."""
    rcs, p_low = scenario.uav.rcs, scenario.game.p_low
    if rcs.model != "peaks" or rcs.base_cos_db or rcs.base_sin_db:
        raise SystemExit("the taut route needs a flat base RCS (model: peaks)")
    radars = [{"x_km": r.x_km, "y_km": r.y_km,
               "detection": {"pd": r.detection.pd, "range_km": r.detection.range_km,
                             "rcs_dbsm": r.detection.rcs_dbsm}} for r in scenario.radars]
    quiet, pfa = 10 ** (rcs.base_rcs_dbsm / 10), scenario.radars[0].pfa
    if any(r.pfa != pfa for r in scenario.radars):
        raise SystemExit("the taut route takes one false-alarm probability for all radars")
    xy = np.array([grid.xyz(n)[:2] for n in nodes])
    h = grid.xyz(nodes[0])[2]

    def clear(a, b) -> bool:
        n = max(2, int(np.hypot(*(b - a)) / step_m) + 1)
        line = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
        return bool((_network_pd(line, h, radars, quiet, pfa) <= p_low).all())

    total, first = 0.0, 0
    for a, b in zip(points[:-1], points[1:], strict=True):
        last = first + int(np.argmin(np.hypot(*(xy[first:] - b).T)))
        leg = [np.asarray(a, float), *xy[first + 1:last], np.asarray(b, float)]
        i = 0
        while i < len(leg) - 1:
            j = i + 1
            while j + 1 < len(leg) and clear(leg[i], leg[j + 1]):
                j += 1
            total += float(np.hypot(*(leg[j] - leg[i])))
            i = j
        first = last
    return total / 1e3


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper_scenario2.yaml")
    ap.add_argument("--cell-m", type=float, default=1000.0)
    ap.add_argument("--fine-cell-m", type=float, default=500.0)
    ap.add_argument("--tracks-s", type=float, nargs="+", default=[15.0, 30.0, 60.0, 120.0, 240.0])
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "exposures.json")
    args = ap.parse_args(argv)
    result = {"started": time.strftime("%Y-%m-%dT%H:%M:%S"),
              "runs": [shortest(args.scenario, args.cell_m, args.tracks_s, args.overrides),
                       shortest(args.scenario, args.fine_cell_m, [], args.overrides)]}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
