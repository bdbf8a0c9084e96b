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

import yaml

from radarplan.inputs.loader import Problem, ScenarioError
from radarplan.inputs.objective import PRESETS, complete
from radarplan.inputs.scenario import Scenario
from radarplan.inputs.yaml_reader import MAX_FILE_BYTES
from radarplan.physics.world import build_world
from radarplan.planning.stages.feasibility import InfeasibleScenario, check
from radarplan.planning.stages.pipeline import Options, Plan, PlanningError, Reporter, plan
from radarplan.results import writer as io

__all__ = ["InfeasibleScenario", "PlanResult", "PlanningError", "ScenarioError", "simulate",
           "solve", "validate"]


class PlanResult:
    """A verified plan and everything written about it."""

    def __init__(self, plan: Plan, scenario_path: Path, overrides: list[str],
                 text: str | None = None):
        self.plan, self.scenario_path, self.overrides = plan, scenario_path, overrides
        self.summary = json.loads(json.dumps(io.summary(plan, scenario_path, overrides, text),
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


def solve(scenario, overrides: dict | list[str] | None = None, *,
          objective: str | None = None, rules: bool = True,
          reporter: Reporter | None = None) -> PlanResult:
    """Load, check, plan and verify ``scenario`` as ``radarplan solve`` does.

    ``scenario`` is a file's path, YAML text, a mapping of fields or a ``Scenario``
    (text and mappings name no files); ``overrides`` maps field paths to values
    (``{"game.p_low": 0.3}``) or is a list of ``key.path=value`` strings; ``objective``
    names a preset.
    """
    if objective is not None and objective not in PRESETS:
        raise ScenarioError([Problem("--objective", None, None, "objective",
                                     f"unknown preset {objective!r} (choose one of "
                                     f"{', '.join(PRESETS)})")])
    s, path, overrides, text = _loaded(scenario, overrides)
    world = build_world(s)
    check(s, world)
    result = plan(s, world, Options(rules=rules, reporter=reporter or Reporter(),
                                    weights=complete(PRESETS[objective]) if objective else None))
    return PlanResult(result, path, overrides, text)


def validate(scenario, overrides: dict | list[str] | None = None) -> Scenario:
    """The scenario, read and checked as ``radarplan validate`` does: ``ScenarioError``
    for bad input, ``InfeasibleScenario`` when a proof says no plan can win."""
    s = _loaded(scenario, overrides)[0]
    check(s, build_world(s))
    return s


def simulate(scenario, overrides: dict | list[str] | None = None, *,
             reporter: Reporter | None = None):
    """Fly the mission as ``radarplan simulate`` does: plan at take-off, re-plan as each
    threat appears; the ``Mission`` (its ``won``, ``replans``, ``track``)."""
    from radarplan.app.simulate import simulate as fly

    s = _loaded(scenario, overrides)[0]
    check(s, build_world(s))
    return fly(s, reporter)


def _loaded(scenario, overrides) -> tuple[Scenario, Path, list[str], str | None]:
    """(scenario, the path it came from or a stand-in, the overrides as strings, the
    text it was read from when not a file)."""
    from radarplan.inputs.loader import load_scenario, scenario_from_text
    from radarplan.physics.reach import prune_sites

    if isinstance(overrides, dict):
        overrides = [f"{k}={json.dumps(v)}" for k, v in overrides.items()]
    overrides = list(overrides or [])
    if isinstance(scenario, Scenario) and not overrides:
        # Validated already, its files read and attached: used as it stands.
        text = yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False)
        return scenario, Path(f"<{scenario.name}>"), overrides, text
    if isinstance(scenario, Scenario):
        # Overrides are applied to the fields before validation, as to a file's.
        scenario = scenario.model_dump(mode="json", exclude_none=True)
    if isinstance(scenario, dict):
        text = yaml.safe_dump(json.loads(json.dumps(scenario)), sort_keys=False)
        return (scenario_from_text(text, "<mapping>", None, overrides, prune_sites),
                Path("<mapping>"), overrides, text)
    if isinstance(scenario, str) and "\n" in scenario:
        if len(scenario.encode()) > MAX_FILE_BYTES:
            raise ScenarioError([Problem("<text>", None, None, "",
                                         f"over {MAX_FILE_BYTES} bytes")])
        return (scenario_from_text(scenario, "<text>", None, overrides, prune_sites),
                Path("<text>"), overrides, scenario)
    if not isinstance(scenario, (str, Path)):
        raise TypeError("scenario: a path, YAML text, a mapping or a Scenario (got "
                        f"{type(scenario).__name__})")
    path = Path(scenario)
    return load_scenario(path, overrides, prune_sites), path, overrides, None
