"""Scheduled along a solved peak-free plan: does the corridor the peaks force cost distance?

The planner schedules its exposures along the no-rules path, or along the stealthy grid
route flown smooth on the peak-free RCS within a quarter of the budget (docs/planner.md).
Here the scenario is first planned whole with its RCS peaks removed (``uav.rcs.peaks=[]``,
never exposed), and the scenario as written is then planned along that plan's flown path
(``Options.source``, what a re-plan schedules along).  Beside them, the scenario planned as
``radarplan solve`` plans it, in the same run.  If the peaks only cost distance because the
scheduler starts from a rough path, the plan along the peak-free plan would come in short
of the plain one.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from radarplan.inputs.loader import load_scenario
from radarplan.physics.world import build_world
from radarplan.planning.stages.feasibility import check
from radarplan.planning.stages.formulation import plan_controls
from radarplan.planning.stages.pipeline import Options, Plan, PlanningError, plan
from radarplan.planning.stages.types import Sampled
from radarplan.results import writer as io

ROOT = Path(__file__).resolve().parent.parent


def path_of(planned: Plan) -> Sampled:
    """A plan's flown path as the scheduler takes it: one leg end per route leg."""
    tr = planned.track
    # Phase boundaries on the track's clock can repeat a time; the scheduler needs rising times.
    keep = np.concatenate([[True], np.diff(tr.t) > 1e-9])
    legs = sorted({ph.leg for ph in planned.phases})
    ends = [max(ph.tf for ph in planned.phases if ph.leg == leg) for leg in legs]
    return Sampled(tr.t[keep], tr.x[:, keep], plan_controls(tr.u[:, keep]), ends)


def figures(label: str, planned: Plan | None, wall_s: float, why: str, scenario_path: Path,
            overrides: list[str]) -> dict:
    """A run's row, its figures read from the plan's ``summary.json`` content."""
    row = {"run": label, "wall_s": round(wall_s, 1)}
    if planned is None:
        return row | {"verdict": "no plan", "why": why}
    summary = io.summary(planned, scenario_path, overrides)
    flight = summary["flight"]
    return row | {"verdict": summary["verdict"]["verdict"],
                  "objective": summary["objective"]["value"],
                  "distance_km": round(flight["distance_km"], 2),
                  "time_s": round(flight["time_s"], 1), "fuel_kg": round(flight["fuel_kg"], 1),
                  "tracks": summary["verdict"]["n_exposures"]}


def timed(label: str, scenario_path: Path, overrides: list[str],
          source: Sampled | None = None) -> tuple[dict, Plan | None]:
    scenario = load_scenario(scenario_path, overrides)
    world = build_world(scenario)
    check(scenario, world)
    t0 = time.perf_counter()
    try:
        planned, why = plan(scenario, world, Options(source=source)), ""
    except PlanningError as exc:   # no plan is a figure, not a crash
        planned, why = None, str(exc)
    row = figures(label, planned, time.perf_counter() - t0, why, scenario_path, overrides)
    print(json.dumps(row), flush=True)
    return row, planned


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "paper_scenario2.yaml")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "peak_free_source.json")
    args = ap.parse_args(argv)
    started = time.strftime("%Y-%m-%dT%H:%M:%S")
    rows = [timed("as radarplan solve plans it", args.scenario, args.overrides)[0]]
    row, peak_free = timed("peaks removed", args.scenario, [*args.overrides, "uav.rcs.peaks=[]"])
    rows.append(row)
    if peak_free is not None:
        rows.append(timed("peaks kept, scheduled along the peak-free plan", args.scenario,
                          args.overrides, path_of(peak_free))[0])
    result = {"started": started, "scenario": args.scenario.name,
              "overrides": args.overrides, "rows": rows}
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    return result


if __name__ == "__main__":
    main()
