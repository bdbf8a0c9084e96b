"""The Python API: one function in, one result out (``radarplan.solve``).

    import radarplan
    plan = radarplan.solve("scenario.yaml", overrides={"game.p_low": 0.3})
    plan.won, plan.summary["flight"]["time_s"]
    frame = plan.to_dataframe()          # the trajectory.csv columns (needs pandas)
    plan.write("out/variant")            # the same result folder as `radarplan solve`
    plan.plot("out/variant", fmt="svg")  # the figures

Bad input raises ``ScenarioError`` (its ``problems`` are the CLI's lines); a scenario
proved infeasible raises ``InfeasibleScenario``; no plan found raises ``PlanningError``.
"""

from __future__ import annotations

import io as text_io
import json
from pathlib import Path

from radarplan.inputs.objective import PRESETS, complete
from radarplan.physics.world import build_world
from radarplan.planning.stages.feasibility import InfeasibleScenario, check
from radarplan.planning.stages.pipeline import Options, Plan, PlanningError, Reporter, plan
from radarplan.results import writer as io

__all__ = ["InfeasibleScenario", "PlanResult", "PlanningError", "solve"]


class PlanResult:
    """A verified plan and everything written about it."""

    def __init__(self, plan: Plan, scenario_path: Path, overrides: list[str]):
        self.plan, self.scenario_path, self.overrides = plan, scenario_path, overrides
        self.summary = json.loads(json.dumps(io.summary(plan, scenario_path, overrides),
                                             default=float))

    @property
    def won(self) -> bool:
        return self.plan.won

    @property
    def verdict(self):
        return self.plan.verdict

    def __repr__(self) -> str:
        f = self.summary["flight"]
        return (f"PlanResult({self.plan.scenario.name!r}: {self.plan.verdict.label}, "
                f"{f['time_s']:.0f} s, {f['distance_km']:.1f} km, {f['fuel_kg']:.1f} kg)")

    def to_dataframe(self):
        """The trajectory as a pandas DataFrame, column for column as trajectory.csv."""
        try:
            import pandas as pd
        except ImportError:
            raise ImportError("to_dataframe needs pandas: pip install pandas") from None
        return pd.read_csv(text_io.StringIO(self._csv_text()))

    def write(self, out_dir: str | Path, figures: bool = True) -> Path:
        """Write the result folder (replaced whole, as by ``radarplan solve``)."""
        from radarplan.results.figures import figures_of

        out_dir = Path(out_dir)
        draw = (lambda folder: figures_of(folder, self.plan.scenario, self.plan.world)) \
            if figures else None
        io.write_result(self.plan, out_dir, self.summary, extra=draw)
        return out_dir

    def plot(self, out_dir: str | Path, fmt: str = "png", dpi: int = 150) -> list[Path]:
        """Draw the figures (png, svg, pdf; html for one interactive page) into out_dir."""
        from radarplan.results.figures import all_figures
        from radarplan.results.reader import parse_trajectory

        trajectory = parse_trajectory(self._csv_text().encode(), Path("trajectory.csv"),
                                      self.plan.scenario)
        return all_figures(trajectory, self.plan.scenario, self.plan.world, Path(out_dir),
                           fmt, dpi)

    def _csv_text(self) -> str:
        buffer = text_io.StringIO()
        io.write_trajectory(self.plan, buffer)
        return buffer.getvalue()


def solve(scenario: str | Path, overrides: dict | list[str] | None = None, *,
          objective: str | None = None, rules: bool = True,
          reporter: Reporter | None = None) -> PlanResult:
    """Load, check, plan and verify ``scenario`` as ``radarplan solve`` does.

    ``overrides`` maps field paths to values (``{"game.p_low": 0.3}``) or is a list of
    ``key.path=value`` strings; ``objective`` names a preset.
    """
    from radarplan.inputs.loader import load_scenario
    from radarplan.physics.reach import prune_sites

    path = Path(scenario)
    if isinstance(overrides, dict):
        overrides = [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
    overrides = list(overrides or [])
    if objective is not None and objective not in PRESETS:
        raise ValueError(f"unknown preset {objective!r} (choose one of {', '.join(PRESETS)})")
    s = load_scenario(path, overrides, prune_sites)
    world = build_world(s)
    check(s, world)
    result = plan(s, world, Options(rules=rules, reporter=reporter or Reporter(),
                                    weights=complete(PRESETS[objective]) if objective else None))
    return PlanResult(result, path, overrides)
