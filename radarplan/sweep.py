"""Pareto studies over objective weights: solve a grid, mark the dominated plans."""

from __future__ import annotations

import csv
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from radarplan.scenario import Scenario
from radarplan.world import World

TERMS = ("time_s", "mean_stealth_pd", "fuel_kg")


@dataclass
class SweepPoint:
    weights: tuple[float, float, float]
    verdict: str
    time_s: float | None = None
    mean_stealth_pd: float | None = None
    fuel_kg: float | None = None
    dominated: bool = False
    message: str = ""

    def terms(self) -> np.ndarray | None:
        if self.time_s is None:
            return None
        return np.array([self.time_s, self.mean_stealth_pd, self.fuel_kg])


def grid(w1: list[float], w2: list[float], w3: list[float]) -> list[tuple[float, float, float]]:
    points = [p for p in itertools.product(w1, w2, w3) if sum(p) > 0]
    if not points:
        raise ValueError("the weight grid has no point with a positive weight")
    return points


def mark_dominated(points: list[SweepPoint]) -> None:
    """A won plan is dominated when another won plan is no worse in all three terms and
    better in one; lost or failed plans are out of the comparison (and dominated)."""
    won = [p for p in points if p.verdict == "won" and p.terms() is not None]
    for p in points:
        if p not in won:
            p.dominated = True
            continue
        a = p.terms()
        p.dominated = any(np.all(q.terms() <= a) and np.any(q.terms() < a)
                          for q in won if q is not p)


def run_sequential(scenario_path: Path, scenario: Scenario, world: World,
                   weights: list[tuple[float, float, float]], out_dir: Path,
                   reporter=None) -> list[SweepPoint]:
    """Solve the grid in order, each warm start from the previous point's."""
    from radarplan.io import mean_stealth_pd, summary, write_outputs
    from radarplan.planner.pipeline import Options, PlanningError, Reporter, plan

    points, warm = [], None
    for w in weights:
        try:
            p = plan(scenario, world, Options(weights=w, warm_guess=warm,
                                              reporter=reporter or Reporter()))
        except PlanningError as exc:
            points.append(SweepPoint(w, "none", message=str(exc)))
            continue
        warm = p.warm
        write_outputs(p, out_dir / label(w), summary(p, scenario_path))
        points.append(SweepPoint(w, p.verdict.label, float(p.track.t[-1]), mean_stealth_pd(p),
                                 float(p.track.fuel_kg[-1])))
    return points


def label(w: tuple[float, float, float]) -> str:
    return "w_" + "_".join(f"{x:g}" for x in w)


def write(points: list[SweepPoint], out_dir: Path, scenario_name: str) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "sweep.csv"
    with csv_path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["w1", "w2", "w3", "verdict", *TERMS, "dominated", "message"])
        for p in points:
            w.writerow([*p.weights, p.verdict, *(("" if v is None else f"{v:.6g}") for v in
                                                 (p.time_s, p.mean_stealth_pd, p.fuel_kg)),
                        p.dominated, p.message])
    md = ["| w1 | w2 | w3 | verdict | time (s) | mean stealth Pd | fuel (kg) | on the front |",
          "|---|---|---|---|---|---|---|---|"]
    for p in points:
        vals = ["-" if v is None else f"{v:.4g}" for v in (p.time_s, p.mean_stealth_pd, p.fuel_kg)]
        md.append(f"| {p.weights[0]:g} | {p.weights[1]:g} | {p.weights[2]:g} | {p.verdict} | "
                  + " | ".join(vals) + f" | {'no' if p.dominated else 'yes'} |")
    md_path = out_dir / "sweep.md"
    md_path.write_text("\n".join(md) + "\n")
    fig, ax = plt.subplots(figsize=(7, 5))
    solved = [p for p in points if p.terms() is not None]
    if solved:
        pd = [p.mean_stealth_pd for p in solved]
        front = [p for p in solved if not p.dominated]
        rest = [p for p in solved if p.dominated]
        sc = ax.scatter([p.time_s for p in front], [p.fuel_kg for p in front],
                        c=[p.mean_stealth_pd for p in front], cmap="viridis", s=60,
                        vmin=min(pd), vmax=max(pd) + 1e-12, label="non-dominated", zorder=3)
        ax.scatter([p.time_s for p in rest], [p.fuel_kg for p in rest], facecolors="none",
                   edgecolors="grey", s=60, label="dominated or lost")
        for p in solved:
            ax.annotate("/".join(f"{x:g}" for x in p.weights), (p.time_s, p.fuel_kg),
                        fontsize=7, textcoords="offset points", xytext=(4, 4))
        fig.colorbar(sc, ax=ax, label="mean stealth-phase Pd")
    ax.set_xlabel("flight time (s)")
    ax.set_ylabel("fuel (kg)")
    ax.set_title(f"{scenario_name}: Pareto front over weights w1/w2/w3")
    ax.legend(fontsize=8)
    png = out_dir / "pareto.png"
    fig.savefig(png, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return [csv_path, md_path, png]
