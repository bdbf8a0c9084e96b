"""The same command, quiet and under load: identical verdicts, objectives and counted work?

    python benchmarks/determinism.py                 # make bench-determinism
    python benchmarks/determinism.py --count 4 --budget-s 20

Each case is run twice, one after the other: on a quiet machine, then with two CPU-bound
processes beside it (on a two-core machine every core is shared with the planner).  The
cases: the shipped scenarios, corpus scenarios generated with a seed never used to tune
the planner (budget cut short, so that the budget decides where the search stops), and
`radarplan simulate` on the pop-up threat.  Written to benchmarks/determinism.json.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("far_radar.yaml", "paper_scenario1.yaml", "terrain/ridge.yaml",
           "radar_line_gap.yaml")
# Not the corpus's tuning seed (2026): a set nobody looked at while the planner was tuned.
HELD_OUT_SEED = 7077


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


class Load:
    """Two CPU-bound processes, for as long as the ``with`` block runs."""

    def __enter__(self):
        context = multiprocessing.get_context("spawn")
        self.stop = context.Event()
        self.burners = [context.Process(target=_spin, args=(self.stop,)) for _ in range(2)]
        for b in self.burners:
            b.start()
        return self

    def __exit__(self, *exc):
        self.stop.set()
        for b in self.burners:
            b.join()


def _outcome(command: str, scenario: Path, out: Path, overrides: list[str]) -> dict:
    args = [sys.executable, "-m", "radarplan", command, str(scenario), "-o", str(out),
            "--no-plots", "--quiet"]
    for o in overrides:
        args += ["--set", o]
    t0 = time.perf_counter()
    done = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    summary = out / "summary.json"
    if done.returncode not in (0, 3) or not summary.exists():
        return {"exit": done.returncode, "wall_s": wall, "objective": None, "verdict": "none",
                "work_s": None, "stopped_by": None,
                # The scenario named by its file alone: where it lies is this machine's.
                "said": [line.replace(f"{scenario.parent}/", "") for line in
                         (done.stdout + done.stderr).strip().splitlines()[-1:]]}
    data = json.loads(summary.read_text())
    solver = data.get("solver", {})
    return {"exit": done.returncode, "wall_s": wall,
            "objective": (data.get("objective") or {}).get("value"),
            "verdict": data["verdict"]["verdict"], "work_s": solver.get("work_s"),
            "stopped_by": solver.get("stopped_by"),
            "distance_km": data["flight"]["distance_km"],
            "stages": [(s["name"], s["iterations"], s["status"]) for s in solver.get("stages", [])],
            # simulate: each re-plan's time on the simulated clock and whether it was flown
            "replans": [(r["event"], r["latency_s"], r["verdict"], r["adopted"])
                        for r in (data.get("mission") or {}).get("replans", [])]}


def _cases(args) -> list[tuple[str, str, Path, list[str]]]:
    cases = [(name, "solve", ROOT / "scenarios" / name, []) for name in SHIPPED]
    folder = args.out / "held-out" / "scenarios"
    subprocess.run([sys.executable, "benchmarks/corpus.py", "--count", str(args.count),
                    "--seed", str(HELD_OUT_SEED), "--out", str(args.out / "held-out"),
                    "--only-write"], cwd=ROOT, check=True, capture_output=True)
    for path in sorted(folder.glob("corpus-*.yaml")):
        cases.append((f"held-out {path.stem}", "solve", path,
                      [f"solver.planning_budget_s={args.budget_s}", "world.earth=flat"]))
    cases.append(("popup_threat.yaml (simulate)", "simulate",
                  ROOT / "scenarios" / "popup_threat.yaml", []))
    return cases


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=6, help="held-out corpus scenarios")
    ap.add_argument("--budget-s", type=float, default=30.0,
                    help="their counted planning budget, short enough to bind")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "determinism")
    ap.add_argument("--json", type=Path, default=ROOT / "benchmarks" / "determinism.json")
    args = ap.parse_args(argv)
    rows = []
    for name, command, scenario, overrides in _cases(args):
        quiet = _outcome(command, scenario, args.out / "quiet", overrides)
        with Load():
            busy = _outcome(command, scenario, args.out / "busy", overrides)
        same = all(quiet.get(k) == busy.get(k) for k in (
            "objective", "verdict", "work_s", "stages", "distance_km", "replans", "said"))
        rows.append({"case": name, "same": same, "quiet": quiet, "busy": busy})
        print(f"{name:40s} {'same' if same else 'DIFFERENT':9s} {quiet['verdict']:5s} "
              f"{quiet['objective']!r:>22} quiet {quiet['wall_s']:6.1f} s, busy "
              f"{busy['wall_s']:6.1f} s, counted {quiet['work_s']}", flush=True)
    result = {"held_out_seed": HELD_OUT_SEED, "budget_s": args.budget_s, "rows": rows,
              "identical": sum(r["same"] for r in rows), "cases": len(rows)}
    args.json.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
