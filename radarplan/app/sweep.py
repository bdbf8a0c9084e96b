"""Pareto studies over objective weights: solve a grid, mark the dominated plans.

Weights and measured terms are addressed by the names of ``radarplan.inputs.objective``.
"""

from __future__ import annotations

import csv
import itertools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from radarplan.inputs.objective import TERMS
from radarplan.inputs.scenario import Scenario
from radarplan.physics.world import World

KEYS = tuple(t.key for t in TERMS.values())
# The two terms on the Pareto figure's axes; the third colours the points.
AXES = ("time_s", "fuel_kg", "stealth_pd")


@dataclass
class SweepPoint:
    weights: dict[str, float]
    verdict: str
    terms: dict[str, float] = field(default_factory=dict)   # Term.key -> measured value
    dominated: bool = False
    message: str = ""
    start: str = "default"   # which start the kept plan came from: default or neighbour

    def vector(self) -> np.ndarray | None:
        return np.array([self.terms[k] for k in KEYS]) if self.terms else None


def grid(values: dict[str, list[float]]) -> list[dict[str, float]]:
    """Every combination of the given weights (term name -> values); terms left out
    weigh 0."""
    unknown = [n for n in values if n not in TERMS]
    if unknown:
        raise ValueError(f"unknown objective term {unknown[0]!r} (terms: {', '.join(TERMS)})")
    names = list(values)
    points = [dict(zip(names, combo, strict=True))
              for combo in itertools.product(*(values[n] for n in names))]
    points = [{n: p.get(n, 0.0) for n in TERMS} for p in points if sum(p.values()) > 0]
    if not points:
        raise ValueError("the weight grid has no point with a positive weight")
    return points


def mark_dominated(points: list[SweepPoint]) -> None:
    """A won plan is dominated when another won plan is no worse in every term and better
    in one; lost or failed plans are out of the comparison (and dominated)."""
    won = [p for p in points if p.verdict == "won" and p.terms]
    for p in points:
        if p not in won:
            p.dominated = True
            continue
        a = p.vector()
        p.dominated = any(np.all(q.vector() <= a) and np.any(q.vector() < a)
                          for q in won if q is not p)


def run_sequential(scenario_path: Path, scenario: Scenario, world: World,
                   weights: list[dict[str, float]], out_dir: Path,
                   reporter=None) -> list[SweepPoint]:
    """Solve the grid in order.  After the first point each is solved twice, from the
    default start and from the previous point's no-rules solve, and the better plan kept
    (won first, then the lower objective): a neighbour's start alone can settle in a worse
    local optimum than the one ``radarplan solve`` finds."""
    from radarplan.inputs import objective
    from radarplan.planning import ocp
    from radarplan.planning.stages.pipeline import Options, PlanningError, Reporter, plan
    from radarplan.results.writer import summary, write_result

    # The weights are the NLPs' parameters: a point re-solves the solvers built for the
    # points before it wherever its stages have the same structure.
    points, seed, cache = [], None, ocp.SolverCache()
    for w in weights:
        tries = []
        for start, source in (("default", None), ("neighbour", seed)):
            if start == "neighbour" and source is None:
                continue
            try:
                tries.append((start, plan(scenario, world, Options(
                    weights=w, seed=source, reporter=reporter or Reporter(), cache=cache))))
            except PlanningError as exc:
                failure = str(exc)
        if not tries:
            points.append(SweepPoint(w, "none", message=failure))
            continue
        start, p = min(tries, key=lambda sp: (not sp[1].won, sp[1].result.objective))
        seed = p.no_rules
        write_result(p, out_dir / label(w), summary(p, scenario_path))
        points.append(SweepPoint(w, p.verdict.label, objective.measure_all(p.track),
                                 start=start))
    return points


def label(w: dict[str, float]) -> str:
    return "w_" + "_".join(f"{name}{value:g}" for name, value in w.items())


def write(points: list[SweepPoint], out_dir: Path, scenario_name: str) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(TERMS)
    csv_path = out_dir / "sweep.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*(f"w_{n}" for n in names), "verdict", *KEYS, "dominated", "start",
                    "message"])
        for p in points:
            w.writerow([*(p.weights.get(n, 0.0) for n in names), p.verdict,
                        *(f"{p.terms[k]:.6g}" if p.terms else "" for k in KEYS),
                        p.dominated, p.start, p.message])
    md = ["| " + " | ".join([*(f"w {n}" for n in names), "verdict", *KEYS, "on the front"])
          + " |", "|" + "---|" * (len(names) + len(KEYS) + 2)]
    for p in points:
        vals = [f"{p.terms[k]:.4g}" if p.terms else "-" for k in KEYS]
        md.append("| " + " | ".join([*(f"{p.weights.get(n, 0.0):g}" for n in names), p.verdict,
                                      *vals, "no" if p.dominated else "yes"]) + " |")
    md_path = out_dir / "sweep.md"
    md_path.write_text("\n".join(md) + "\n")
    fig, ax = plt.subplots(figsize=(7, 5))
    solved = [p for p in points if p.terms]
    x_key, y_key, c_key = AXES
    if solved:
        colour = [p.terms[c_key] for p in solved]
        front = [p for p in solved if not p.dominated]
        rest = [p for p in solved if p.dominated]
        sc = ax.scatter([p.terms[x_key] for p in front], [p.terms[y_key] for p in front],
                        c=[p.terms[c_key] for p in front], cmap="viridis", s=60,
                        vmin=min(colour), vmax=max(colour) + 1e-12, label="non-dominated",
                        zorder=3)
        ax.scatter([p.terms[x_key] for p in rest], [p.terms[y_key] for p in rest],
                   facecolors="none", edgecolors="grey", s=60, label="dominated or lost")
        for p in solved:
            ax.annotate("/".join(f"{p.weights.get(n, 0.0):g}" for n in names),
                        (p.terms[x_key], p.terms[y_key]), fontsize=7,
                        textcoords="offset points", xytext=(4, 4))
        fig.colorbar(sc, ax=ax, label="mean stealth-phase Pd")
    ax.set_xlabel("flight time (s)")
    ax.set_ylabel("fuel (kg)")
    ax.set_title(f"{scenario_name}: Pareto front over weights " + "/".join(names))
    ax.legend(fontsize=8)
    png = out_dir / "pareto.png"
    fig.savefig(png, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return [csv_path, md_path, png]
