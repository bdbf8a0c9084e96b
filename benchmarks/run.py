"""radarplan benchmarks: end to end, per stage, scaling and build choices; prints JSON.

    python benchmarks/run.py                 # everything (long: Scenario 2 included)
    python benchmarks/run.py --quick         # Scenario 1, small scaling grid, ablations
    python benchmarks/run.py --smoke         # the smallest case of each part (for tests)

Results go to stdout and to benchmarks/results.json (``--out``). Each scaling case runs
in a fresh process so its memory peak is its own.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from radarplan.inputs.loader import load_scenario  # noqa: E402
from radarplan.inputs.scenario import PhaseKind, Scenario  # noqa: E402
from radarplan.physics.world import build_world  # noqa: E402
from radarplan.planning import ocp  # noqa: E402
from radarplan.planning.stages import guess as guesses  # noqa: E402
from radarplan.planning.stages.formulation import build_problem, references  # noqa: E402
from radarplan.planning.stages.types import PhasePlan, Schedule  # noqa: E402


def _spread(values: list[float]) -> dict:
    return {"median": statistics.median(values), "min": min(values), "max": max(values),
            "runs": len(values)}


def end_to_end(path: Path, repeats: int, candidates: int | None,
               overrides: list[str] | None = None) -> dict:
    """The whole solve command's work, in process: plan, verify, write (no figures)."""
    import tempfile

    from radarplan.planning.stages.pipeline import Options, PlanningError, plan
    from radarplan.results.writer import summary, write_outputs

    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s = load_scenario(path, overrides)
        world = build_world(s)
        t_model = time.perf_counter() - t0
        try:
            p = plan(s, world, Options(candidate_budget=candidates))
        except PlanningError as exc:
            return {"scenario": path.name, "overrides": overrides, "failed": str(exc),
                    "wall_s": time.perf_counter() - t0}
        t_plan = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            write_outputs(p, Path(tmp), summary(p, path))
        t_write = time.perf_counter() - t_plan
        total = time.perf_counter() - t0
        stages: dict[str, list[float]] = {}
        for st in p.stages:
            stages.setdefault(st.name, []).append(st.wall_s)
        full = [st for st in p.stages if st.name == "full solve"]
        runs.append({
            "total_s": total, "model_build_s": t_model, "write_s": t_write,
            "ipopt_s": sum(st.ipopt_s for st in p.stages),
            "nlp_build_s": sum(st.build_s for st in p.stages),
            "verify_s": sum(st.wall_s for st in p.stages if st.name == "verify"),
            "full_solve_wall_s": sum(st.wall_s for st in full),
            "full_solve_ipopt_s": sum(st.ipopt_s for st in full),
            "stages": [{"name": st.name, "wall_s": st.wall_s, "ipopt_s": st.ipopt_s,
                        "build_s": st.build_s, "iterations": st.iterations,
                        "status": st.status} for st in p.stages],
            "verdict": p.verdict.label, "candidates": len(p.candidates),
            "objective": p.result.objective,
        })
    totals = [r["total_s"] for r in runs]
    ipopt = [r["ipopt_s"] for r in runs]
    return {
        "scenario": path.name, "overrides": overrides, "total_s": _spread(totals), "ipopt_s": _spread(ipopt),
        "overhead_total_over_ipopt": statistics.median(t / i for t, i in zip(totals, ipopt,
                                                                             strict=True)),
        "full_solve_overhead": statistics.median(
            r["full_solve_wall_s"] / r["full_solve_ipopt_s"] for r in runs
            if r["full_solve_ipopt_s"] > 0) if any(r["full_solve_ipopt_s"] for r in runs)
        else None,
        "model_build_s": _spread([r["model_build_s"] for r in runs]),
        "nlp_build_s": _spread([r["nlp_build_s"] for r in runs]),
        "verify_s": _spread([r["verify_s"] for r in runs]),
        "write_s": _spread([r["write_s"] for r in runs]),
        "last_run": runs[-1],
    }


def layout_scenario(n_radars: int) -> Scenario:
    """A 200 km straight leg with radars on two rows beside it, none close enough to
    force an exposure at the quiet aspect."""
    radars = []
    for i in range(n_radars):
        x = -90.0 + 180.0 * (i // 2) / max(1, (n_radars - 1) // 2)
        y = 60.0 if i % 2 == 0 else -60.0
        radars.append({"name": f"R{i + 1}", "x_km": x, "y_km": y,
                       "detection": {"range_km": 20.0, "rcs_dbsm": -20.0, "pd": 0.2}})
    return Scenario.model_validate({
        "name": f"layout-{n_radars}", "radars": radars,
        "route": {"start": {"x_km": -100, "y_km": 0, "altitude_m": 1000},
                  "end": {"x_km": 100, "y_km": 0}}})


def per_iteration(n_radars: int, nodes: int, build: ocp.Build | None = None,
                  hessian: str = "exact", iterations: int = 15) -> dict:
    """Cost per IPOPT iteration of one stealth phase with Pd constraints, a fixed
    iteration count (the problem's size, not its difficulty, is being measured)."""
    s = layout_scenario(n_radars)
    world = build_world(s)
    schedule = Schedule([PhasePlan(PhaseKind.STEALTH, 0, 900.0)])
    problem = build_problem(s, world, schedule, weights=s.objective.resolved(),
                            refs=references(s, world), interval_s=1e9)
    problem = ocp.Problem([ocp.Phase(**{**vars(problem.phases[0]),
                                        "mesh": ocp.Mesh.uniform(1, nodes)})],
                          parameters=problem.parameters)
    t0 = time.perf_counter()
    r = ocp.solve(problem, guess=guesses.straight_line(s, schedule), max_iterations=iterations,
                  build=build, ipopt_options={"hessian_approximation": hessian})
    wall = time.perf_counter() - t0
    it = max(r.stats.iterations, 1)
    return {"radars": n_radars, "nodes": nodes, "iterations": r.stats.iterations,
            "ipopt_s": r.stats.ipopt_s, "build_s": r.stats.build_s, "wall_s": wall,
            "per_iteration_ms": 1e3 * r.stats.ipopt_s / it,
            "peak_rss_mb": peak_rss_mb()}


def peak_rss_mb() -> float:
    """This process's peak resident memory.  VmHWM where Linux has it: ru_maxrss survives
    exec, so a fresh child would report the parent's peak (measured: 1132 MB for every
    case after Scenario 2 ran in the parent)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _in_fresh_process(kind: str, **kw) -> dict:
    code = (f"import json, sys; sys.path.insert(0, {str(ROOT)!r}); "
            f"sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import run; "
            f"print(json.dumps(run._case({kind!r}, {kw!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _case(kind: str, kw: dict) -> dict:
    if kind == "reuse":
        return {**reuse(Path(kw["path"]), kw["shared"]), "peak_rss_mb": peak_rss_mb()}
    if kind == "end_to_end":
        return {**end_to_end(Path(kw["path"]), 1, None, kw["overrides"]),
                "peak_rss_mb": peak_rss_mb()}
    if kind == "scaling":
        return per_iteration(kw["radars"], kw["nodes"])
    build = ocp.Build(kw.get("derivatives", "assembled"), kw.get("expand", False))
    return per_iteration(kw["radars"], kw["nodes"], build, kw.get("hessian", "exact"))


def _slope(xs: list[float], ys: list[float]) -> float:
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def scaling(radar_counts: list[int], node_counts: list[int]) -> dict:
    by_radars = [_in_fresh_process("scaling", radars=n, nodes=20) for n in radar_counts]
    by_nodes = [_in_fresh_process("scaling", radars=6, nodes=n) for n in node_counts]
    out = {"by_radars": by_radars, "by_nodes": by_nodes}
    if len(radar_counts) > 1:
        out["radar_exponent"] = _slope(radar_counts, [c["per_iteration_ms"] for c in by_radars])
    if len(node_counts) > 1:
        out["node_exponent"] = _slope(node_counts, [c["per_iteration_ms"] for c in by_nodes])
    return out


# The first plan twice (a second identical run), then other weightings.
REUSE_WEIGHTS = [{"time": 1.0, "stealth_pd": 1.0, "fuel": 1.0},
                 {"time": 1.0, "stealth_pd": 1.0, "fuel": 1.0}, {"time": 1.0, "fuel": 1.0},
                 {"time": 2.0, "stealth_pd": 1.0, "fuel": 1.0}]


def reuse(path: Path, shared: bool) -> dict:
    """A weight sweep planned in one process, with one solver cache shared by the plans
    (the weights are NLP parameters) or a new one per plan (every NLP built)."""
    from radarplan.planning.stages.pipeline import OWN_WEIGHTS, Options, plan

    s = load_scenario(path)
    world = build_world(s)
    cache = ocp.SolverCache() if shared else None
    points = []
    for w in REUSE_WEIGHTS:
        t0 = time.perf_counter()
        p = plan(s, world, Options(weights=w, cache=cache))
        solved = [st for st in p.stages if st.iterations]
        points.append({"weights": w, "wall_s": time.perf_counter() - t0,
                       "nlp_build_s": sum(st.build_s for st in p.stages),
                       # A plan re-solved on its own weights re-uses its own NLP.
                       "stages": len(solved), "reused": sum(
                           st.reused for st in solved if st.name != OWN_WEIGHTS),
                       "objective": p.result.objective, "verdict": p.verdict.label})
    return {"scenario": path.name, "shared_cache": shared, "points": points,
            "wall_s": sum(pt["wall_s"] for pt in points)}


def reuse_pair(path: Path) -> dict:
    fresh = _in_fresh_process("reuse", path=str(path), shared=False)
    shared = _in_fresh_process("reuse", path=str(path), shared=True)
    return {"fresh": fresh, "shared": shared, "max_objective_gap": max(
        abs(a["objective"] - b["objective"]) / abs(a["objective"])
        for a, b in zip(fresh["points"], shared["points"], strict=True))}


def parallel_candidates(path: Path, jobs: list[int]) -> list[dict]:
    """Every candidate solved (candidate_search: all), serially and in worker processes:
    the whole planning run, and whether the plans are the same."""
    out = []
    for n in jobs:
        sets = ["solver.candidate_search=all", f"solver.candidate_jobs={n}"]
        case = _in_fresh_process("end_to_end", path=str(path), overrides=sets)
        out.append({"jobs": n, "total_s": case["total_s"]["median"],
                    "objective": case["last_run"]["objective"],
                    "peak_rss_mb": case["peak_rss_mb"]})
    return out


ABLATIONS = [("assembled derivatives, MX (shipped)", {}),
             ("assembled derivatives, expanded to SX", {"expand": True}),
             ("CasADi AD of the whole NLP, SX (before)", {"derivatives": "casadi", "expand": True}),
             ("CasADi AD of the whole NLP, MX", {"derivatives": "casadi"}),
             ("limited-memory Hessian", {"hessian": "limited-memory"})]


def ablations(radars: int, nodes: int, which=range(len(ABLATIONS))) -> list[dict]:
    out = []
    for label, kw in (ABLATIONS[i] for i in which):
        case = _in_fresh_process("ablation", radars=radars, nodes=nodes, **kw)
        out.append({"variant": label, **case})
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--smoke", action="store_true")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results.json")
    args = ap.parse_args(argv)
    results = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                           "platform": platform.platform()},
               "started": time.strftime("%Y-%m-%dT%H:%M:%S")}
    if args.smoke:
        results["end_to_end"] = [end_to_end(ROOT / "tests" / "data" / "small_crossing.yaml",
                                            1, 1)]
        results["scaling"] = scaling([2], [10])
        results["ablations"] = ablations(2, 10, [0, 2])
        results["reuse"] = reuse_pair(ROOT / "tests" / "data" / "small_crossing.yaml")
    else:
        results["end_to_end"] = [end_to_end(ROOT / "scenarios" / "far_radar.yaml",
                                            args.repeat, None),
                                 end_to_end(ROOT / "scenarios" / "paper_scenario1.yaml",
                                            args.repeat, None)]
        if not args.quick:
            # Scenario 2 takes about 5 minutes: one run, one candidate, each NLP capped at
            # 10 minutes so a regression still reports where it stands.
            results["end_to_end"].append(end_to_end(
                ROOT / "scenarios" / "paper_scenario2.yaml", 1, 1,
                ["solver.max_wall_time_s=600"]))
        radars = [2, 6, 12, 24] if args.quick else [2, 6, 12, 24, 48]
        nodes = [10, 20, 40] if args.quick else [10, 20, 40, 80]
        results["scaling"] = scaling(radars, nodes)
        results["ablations"] = ablations(6, 20)
        results["reuse"] = reuse_pair(ROOT / "scenarios" / "paper_scenario1.yaml")
        results["parallel_candidates"] = parallel_candidates(
            ROOT / "scenarios" / "paper_scenario1.yaml", [1, 2])
    results["finished"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    text = json.dumps(results, indent=2, default=float)
    print(text)
    if not args.smoke:
        args.out.write_text(text + "\n")
    return results


if __name__ == "__main__":
    main()
