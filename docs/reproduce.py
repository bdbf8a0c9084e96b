"""Re-run the paper's scenarios and the other readings of what it leaves out.

    python docs/reproduce.py            # every run (long: Scenario 2 included)
    python docs/reproduce.py --only s1  # runs whose names start with s1 (several allowed)

Each run is one ``radarplan solve`` command into out/reproduce/<run>/; its figures are
copied to docs/reproduction/, its summary into docs/reproduction/results.json, and the
tables between the ``results`` markers of docs/reproduction.md are rewritten from them.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "out" / "reproduce"
FIGURES = ROOT / "docs" / "reproduction"
DOC = ROOT / "docs" / "reproduction.md"
S1, S2 = "scenarios/paper_scenario1.yaml", "scenarios/paper_scenario2.yaml"


def _both_radars(field: str, value: str, count: int) -> list[str]:
    return [arg for i in range(count) for arg in ("--set", f"radars.{i}.{field}={value}")]


# Bounds on the runs that may not converge, so that a reproduction always finishes.
LIMITS = ["--set", "solver.max_wall_time_s=300", "--set", "solver.planning_budget_s=900"]

# name, scenario, extra CLI arguments, what the run is
RUNS: list[tuple[str, str, list[str], str]] = [
    ("s1a", S1, [], "(a) integrated objective"),
    ("s1b", S1, ["--objective", "min_fuel", "--no-radar-rules"], "(b) minimum fuel, rules off"),
    ("s1c", S1, ["--objective", "min_detection"], "(c) minimum detection"),
    ("s1a-readingA", S1, [*_both_radars("detection.pd", "0.5", 2), *LIMITS],
     "(a), detecting range read at Pd 0.5"),
    ("s1b-readingA", S1, ["--objective", "min_fuel", "--no-radar-rules",
                          *_both_radars("detection.pd", "0.5", 2)],
     "(b), detecting range read at Pd 0.5"),
    ("s1a-lorentzian", S1, ["--set", "uav.rcs.peak_shape=lorentzian", *LIMITS],
     "(a), Lorentzian peaks"),
    ("s1a-width10db", S1, ["--set", "uav.rcs.width_meaning=full_width_10db", *LIMITS],
     "(a), 2 deg read as the -10 dB full width"),
    ("s1a-pfa1e-4", S1, [*_both_radars("pfa", "1.0e-4", 2), *LIMITS], "(a), Pfa 1e-4"),
    ("s1b-kgph", S1, ["--objective", "min_fuel", "--no-radar-rules", "--set",
                      "uav.fuel.flow_unit=kg_per_h"], "(b), fuel flow read in kg/h"),
    ("s2", S2, ["--candidates", "1", *LIMITS], "integrated objective"),
    ("s2-norules", S2, ["--objective", "min_fuel", "--no-radar-rules"],
     "minimum fuel, rules off"),
]

EXIT_MEANING = {0: "won", 2: "bad input", 3: "lost", 4: "no plan"}


def run(name: str, scenario: str, extra: list[str]) -> dict:
    out = OUT / name
    shutil.rmtree(out, ignore_errors=True)
    # Paths relative to the checkout (the command runs there), so the record holds no
    # machine's own directories.
    cmd = [sys.executable, "-m", "radarplan", "solve", scenario, "-o",
           str(out.relative_to(ROOT)), "--quiet", *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    record = {"name": name, "command": "radarplan solve " + " ".join(cmd[4:]),
              "exit": EXIT_MEANING.get(proc.returncode, f"exit {proc.returncode}"),
              "wall_s": time.perf_counter() - t0,
              "message": [line for line in (proc.stdout + proc.stderr).splitlines()
                          if any(ch.isalnum() for ch in line)][-1:]}
    summary = out / "summary.json"
    if summary.exists():
        record["summary"] = json.loads(summary.read_text())
        if scenario == S2 and (out / "trajectory.csv").exists():
            record["claims"] = s2_claims(out / "trajectory.csv")
        FIGURES.mkdir(parents=True, exist_ok=True)
        for png in sorted(out.glob("*.png")):
            shutil.copy(png, FIGURES / f"{name}_{png.name}")
    return record


NEAR_T1_KM = 30.0
FRONT_ARC_DEG = 56.0   # the quiet arc around the nose, between the 300 and 60 deg peaks


def s2_claims(csv_path: Path) -> dict:
    """Sec. 5.2's qualitative claims measured on a flown Scenario 2 trajectory CSV."""
    import numpy as np

    from radarplan.inputs.loader import load_scenario
    from radarplan.results.figures import read_trajectory

    scenario = load_scenario(ROOT / S2)
    sites = {r.name: (r.x_km, r.y_km) for r in scenario.radars}
    sites.update({p.name: (p.x_km, p.y_km) for p in scenario.route.waypoints})
    tr = read_trajectory(csv_path)
    xy = np.column_stack([tr["x_km"], tr["y_km"]])

    def passes_between(a: str, b: str) -> list[float]:
        p, q = np.array(sites[a], float), np.array(sites[b], float)
        d = q - p
        side = np.sign(d[0] * (xy[:, 1] - p[1]) - d[1] * (xy[:, 0] - p[0]))
        hits = np.flatnonzero(side[:-1] * side[1:] < 0)
        along = [float(np.dot(xy[k] - p, d) / np.dot(d, d)) for k in hits]
        return [round(float(tr.t[k])) for k, s in zip(hits, along, strict=True) if 0 < s < 1]

    rx, ry = sites["R5"]
    bearing = np.degrees(np.arctan2(ry - xy[:, 1], rx - xy[:, 0]))
    aspect = (tr["heading_deg"] - bearing + 180) % 360 - 180
    near = np.hypot(*(xy - sites["T1"]).T) < NEAR_T1_KM
    return {"between_R3_R4_s": passes_between("R3", "R4"),
            "between_R1_R2_s": passes_between("R1", "R2"),
            "R5_abs_aspect_near_T1_median_deg": float(np.median(np.abs(aspect[near])))
            if near.any() else None,
            "R5_in_front_arc_near_T1": float(np.mean(np.abs(aspect[near]) < FRONT_ARC_DEG))
            if near.any() else None}


def claims_text(rec: dict | None) -> str:
    s = (rec or {}).get("summary")
    c = (rec or {}).get("claims")
    if not s or not c:
        return "No Scenario 2 trajectory to check the claims on."
    v = s["verdict"]
    rows = [
        ("evasive manoeuvre between R3 and R4", _yes(c["between_R3_R4_s"]),
         _between("R3", "R4", c["between_R3_R4_s"])),
        ("evasive manoeuvre between R1 and R2", _yes(c["between_R1_R2_s"]),
         _between("R1", "R2", c["between_R1_R2_s"])),
        ("nose pointed at R5 near T1", _yes((c["R5_in_front_arc_near_T1"] or 0) > 0.5),
         f"within {NEAR_T1_KM:g} km of T1, R5's aspect is {c['R5_abs_aspect_near_T1_median_deg']:.0f}"
         f" deg off the nose (median) and within the +-{FRONT_ARC_DEG:g} deg front arc "
         f"{100 * (c['R5_in_front_arc_near_T1'] or 0):.0f} % of the time"),
        ("exposures shorter than 15 s", _yes(v["max_exposure_s"] <= 15.0),
         f"{v['n_exposures']} radar tracks, the longest {v['max_exposure_s']:.1f} s"),
        ("low Pd in stealth phases", _yes(s["objective"]["terms"]["stealth_pd"] < 0.2),
         f"mean stealth-phase Pd {s['objective']['terms']['stealth_pd']:.3f}, "
         f"max {v['max_pd_in_stealth']:.3f} (p_low 0.2)"),
    ]
    return "\n".join(["| paper's claim (Sec. 5.2) | ours | measured |", "|---|---|---|",
                      *(f"| {a} | {b} | {c} |" for a, b, c in rows)])


def _between(a: str, b: str, times: list[float]) -> str:
    if not times:
        return f"never crosses the line from {a} to {b}: the route goes round both"
    return f"crosses the line from {a} to {b} at t = {', '.join(f'{t:g}' for t in times)} s"


def _yes(flag) -> str:
    return "yes" if flag else "no"


def _row(rec: dict, what: str) -> str:
    s = rec.get("summary")
    if s is None:
        return f"| {rec['name']} | {what} | - | - | - | - | - | - | {rec['exit']}: " \
               f"{' '.join(rec['message'])} |"
    f, v = s["flight"], s["verdict"]
    mean_pd = s["objective"]["terms"]["stealth_pd"]
    return (f"| {rec['name']} | {what} | {f['time_s']:.0f} | {f['distance_km']:.1f} | "
            f"{f['fuel_kg']:.1f} | {v['max_exposure_s']:.1f} | {v['n_exposures']} | "
            f"{mean_pd:.3f} | {v['verdict']} |")


def table(records: dict[str, dict]) -> str:
    head = ("| run | what | time s | distance km | fuel kg | longest exposure s | exposures | "
            "mean stealth Pd | verdict |\n|---|---|---|---|---|---|---|---|---|")
    rows = [_row(records[name], what) for name, _, _, what in RUNS if name in records]
    lines = [head, *rows]
    a, c = records.get("s1a", {}).get("summary"), records.get("s1c", {}).get("summary")
    if a and c:
        def change(key):
            return 100.0 * (a["flight"][key] - c["flight"][key]) / c["flight"][key]
        lines += ["", "(a) against (c): time {:+.1f} %, distance {:+.1f} %, fuel {:+.1f} % "
                  "(paper: -16.3 %, -3.9 %, -16.2 %).".format(
                      change("time_s"), change("distance_km"), change("fuel_kg"))]
    return "\n".join(lines)


def rewrite_doc(text: str, marker: str = "results") -> None:
    doc = DOC.read_text()
    start, end = f"<!-- {marker}:start -->", f"<!-- {marker}:end -->"
    head, _, rest = doc.partition(start)
    _, _, tail = rest.partition(end)
    DOC.write_text(f"{head}{start}\n{text}\n{end}{tail}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="*", default=[""], help="run only names starting with these")
    args = ap.parse_args()
    results_file = FIGURES / "results.json"
    records = json.loads(results_file.read_text()) if results_file.exists() else {}
    for name, scenario, extra, _ in RUNS:
        if not any(name.startswith(prefix) for prefix in args.only):
            continue
        print(f"{name}: radarplan solve {scenario} {' '.join(extra)}", flush=True)
        records[name] = run(name, scenario, extra)
        print(f"  {records[name]['exit']} in {records[name]['wall_s']:.0f} s", flush=True)
        FIGURES.mkdir(parents=True, exist_ok=True)
        results_file.write_text(json.dumps(records, indent=1, default=str))
    rewrite_doc(table(records))
    rewrite_doc(claims_text(records.get("s2")), "s2claims")
    print(table(records))


if __name__ == "__main__":
    main()
