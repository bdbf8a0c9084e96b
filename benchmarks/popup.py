"""Pop-up threats on Scenario 1: re-plan latency and flown verdicts over random draws.

Each draw adds one short-range radar 20-30 km ahead of the aircraft (along its planned
track, a few km to either side) that switches on at a random time mid-route, and flies the
mission with ``radarplan.app.simulate.simulate`` (the take-off plan is planned once and shared).
Whether a winning continuation exists is checked independently of the planner: a
never-exposed grid route at the quietest aspect from where the re-plan starts to the end
(the corpus benchmark's grid check).  Run twice: the default (a horizon manoeuvre within
the 1 s deadline, the rest of the route re-planned while it is flown), and the whole rest
re-planned at once with a deadline long enough for it (60 s).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from corpus import grid_bound_km  # noqa: E402

from radarplan.app.simulate import MIN_KEEP_S, remainder, simulate  # noqa: E402
from radarplan.inputs.loader import load_scenario  # noqa: E402
from radarplan.inputs.scenario import ThreatSpec  # noqa: E402
from radarplan.physics.world import build_world  # noqa: E402
from radarplan.planning.stages.pipeline import Options, plan  # noqa: E402

SCENARIO = ROOT / "scenarios" / "paper_scenario1.yaml"


def draws(takeoff, rng, n: int) -> list[dict]:
    tr = takeoff.track
    out = []
    for _ in range(n):
        t = float(rng.uniform(0.3, 0.7) * tr.t[-1])
        k = int(np.searchsorted(tr.t, t))
        ahead = float(rng.uniform(20e3, 30e3))
        side = float(rng.uniform(-3e3, 3e3))
        heading = tr.x[4, k]
        x = tr.x[0, k] + ahead * math.cos(heading) - side * math.sin(heading)
        y = tr.x[1, k] + ahead * math.sin(heading) + side * math.cos(heading)
        out.append({"name": "T1", "x_km": x / 1e3, "y_km": y / 1e3, "altitude_m": 0.0,
                    "antenna_height_m": 0.0, "appears_at_s": t,
                    "detection": {"range_km": float(rng.uniform(8.0, 14.0)), "rcs_dbsm": -20.0,
                                  "pd": 0.2}})
    return out


def winnable(scenario, takeoff, threat) -> bool:
    """A never-exposed grid route at the quietest aspect from the re-plan's start."""
    from radarplan.app.simulate import Flown, known_at
    rest, _ = remainder(scenario, Flown(takeoff, 0.0, 0),
                        threat.appears_at_s + scenario.replan.deadline_s,
                        known_at(scenario, threat.appears_at_s))
    data = rest.model_dump(mode="json")
    return grid_bound_km(data, None) is not None


# (label, deadline_s, fallback_s, horizon_s, plan kept): the default (the plan flown on
# while the threat cannot see it, else a horizon manoeuvre, within 1 s; the rest planned
# meanwhile), the previous default (the whole rest re-planned at once within 1 s), the
# horizon NLP alone (the plan never kept: what the manoeuvre itself does), and the whole
# rest re-planned at once with a deadline long enough for it.
CONFIGURATIONS = (("horizon", 1.0, 0.0, 60.0, True),
                  ("whole_rest_default_deadline", 1.0, 0.0, 0.0, True),   # the code before
                  ("horizon_manoeuvre_only", 1.0, 0.0, 60.0, False),
                  ("whole_rest_long_deadline", 60.0, 0.0, 0.0, True))


def run(deadline_s: float, fallback_s: float, horizon_s: float, keep: bool,
        threats: list[dict], base, takeoff) -> list[dict]:
    import radarplan.app.simulate as mission

    mission.MIN_KEEP_S = MIN_KEEP_S if keep else math.inf
    rows = []
    for spec in threats:
        scenario = base.model_copy(update={
            "threats": [ThreatSpec(**spec)],
            "replan": base.replan.model_copy(update={"deadline_s": deadline_s,
                                                     "fallback_s": fallback_s,
                                                     "horizon_s": horizon_s})})
        t0 = time.perf_counter()
        mission = simulate(scenario, takeoff=takeoff)
        r = mission.replans[0] if mission.replans else None
        rows.append({"appears_at_s": spec["appears_at_s"], "x_km": spec["x_km"],
                     "y_km": spec["y_km"], "range_km": spec["detection"]["range_km"],
                     "first_step": r.event if r else None,
                     "latency_s": r.latency_s if r else None,
                     "iterations": r.iterations if r else None,
                     "replan_verdict": r.verdict if r else "none",
                     "adopted": bool(r and r.adopted),
                     "notes": [f"{x.event}: {x.note}" for x in mission.replans],
                     "fallback": any("fallback turn flown" in x.note for x in mission.replans),
                     "flown_replans": sum(x.adopted for x in mission.replans),
                     "flown": mission.verdict.label,
                     "reasons": mission.verdict.reasons,
                     "winnable": winnable(scenario, takeoff, ThreatSpec(**spec)),
                     "wall_s": time.perf_counter() - t0})
    return rows


def _summary(rows: list[dict]) -> dict:
    lat = sorted(r["latency_s"] for r in rows if r["latency_s"] is not None)
    ok = [r for r in rows if r["winnable"]]
    return {"draws": len(rows), "latency_median_s": statistics.median(lat) if lat else None,
            "latency_p95_s": float(np.percentile(lat, 95)) if lat else None,
            "winnable": len(ok), "flown_won_of_winnable": sum(r["flown"] == "won" for r in ok),
            "flown_won": sum(r["flown"] == "won" for r in rows),
            "adopted": sum(r["adopted"] for r in rows),
            "first_step_plan_kept": sum("(plan kept)" in (r["first_step"] or "") for r in rows),
            "first_step_manoeuvre": sum("(horizon)" in (r["first_step"] or "") for r in rows),
            "fallbacks": sum(r["fallback"] for r in rows),
            "won_after_fallback": sum(r["fallback"] and r["flown"] == "won" for r in rows)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=20)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "popup.json")
    ap.add_argument("--only", nargs="*", help="run these configurations only")
    args = ap.parse_args(argv)
    base = load_scenario(SCENARIO)
    takeoff = plan(base, build_world(base), Options())
    threats = draws(takeoff, np.random.default_rng(args.seed), args.draws)
    result = {"scenario": SCENARIO.name, "seed": args.seed, "started": time.strftime(
        "%Y-%m-%dT%H:%M:%S")}
    for label, deadline, fallback_s, horizon_s, keep in CONFIGURATIONS:
        if args.only and label not in args.only:
            continue
        rows = run(deadline, fallback_s, horizon_s, keep, threats, base, takeoff)
        result[label] = {"deadline_s": deadline, "fallback_s": fallback_s,
                         "horizon_s": horizon_s, "plan_kept": keep, **_summary(rows),
                         "rows": rows}
    text = json.dumps(result, indent=1, default=float)
    args.out.write_text(text + "\n")
    print(json.dumps({k: {kk: vv for kk, vv in v.items() if kk != "rows"}
                      if isinstance(v, dict) else v for k, v in result.items()}, indent=1))
    return result


if __name__ == "__main__":
    main()
