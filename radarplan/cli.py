"""The ``radarplan`` command line."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from radarplan import __version__
from radarplan.exit_codes import ExitCode
from radarplan.objective import PRESETS, TERMS

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Plan trajectories that win the radar game.")
out = Console()
err = Console(stderr=True, highlight=False, soft_wrap=True)

EXIT_WON, EXIT_BAD_INPUT, EXIT_LOST, EXIT_NO_PLAN = (ExitCode.WON, ExitCode.BAD_INPUT,
                                                     ExitCode.LOST, ExitCode.NO_PLAN)
PRESET_NAMES = tuple(PRESETS)


def _version(value: bool):
    if value:
        typer.echo(f"radarplan {__version__}")
        raise typer.Exit()


@app.callback()
def main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")):
    """Plan trajectories that win the radar game."""


def load_or_exit(path: Path, overrides: list[str] | None = None):
    """Load a scenario; on bad input print one line per problem and exit with code 2."""
    from radarplan.loader import ScenarioError, load_scenario

    try:
        return load_scenario(path, overrides)
    except ScenarioError as exc:
        for problem in exc.problems:
            err.print(str(problem), markup=False)
        raise typer.Exit(EXIT_BAD_INPUT) from None


@app.command()
def validate(scenario: Path = typer.Argument(..., help="Scenario YAML file.")):
    """Check a scenario and print its radars' detection ranges and its route legs."""
    from radarplan.world import build_world, leg_lengths_km, pd_half_ranges_km

    s = load_or_exit(scenario)
    world = build_world(s)
    out.print(f"[bold]{s.name}[/bold]: {len(s.radars)} radars, "
              f"{len(s.route.waypoints)} waypoints. {s.description}".rstrip())
    radars = Table(title="Radars: slant range (km) at which Pd = 0.5")
    for col in ("radar", "band", "x_km", "y_km", "-20 dBsm", "-10 dBsm", "0 dBsm"):
        radars.add_column(col, justify="right" if col not in ("radar", "band") else "left")
    for k, spec in enumerate(s.radars):
        ranges = pd_half_ranges_km(world, k)
        radars.add_row(spec.name, spec.band, f"{spec.x_km:g}", f"{spec.y_km:g}",
                       *(f"{r:.1f}" for r in ranges))
    out.print(radars)
    legs = Table(title="Route legs (straight line)")
    for col in ("leg", "from", "to", "length_km"):
        legs.add_column(col)
    total = 0.0
    for i, (a, b, length) in enumerate(leg_lengths_km(s), start=1):
        legs.add_row(str(i), a, b, f"{length:.1f}")
        total += length
    legs.add_row("", "", "total", f"{total:.1f}")
    out.print(legs)
    g = s.game
    out.print(f"game: t_exposure {g.t_exposure_s:g} s, t_loss {g.t_loss_s:g} s, "
              f"p_low {g.p_low:g}, p_high {g.p_high:g}")
    out.print("[green]scenario is valid[/green]")


@app.command()
def plot(
    result: Path = typer.Argument(..., help="A trajectory.csv or a solve output directory."),
    scenario: Path = typer.Option(None, "--scenario",
                                  help="Scenario file (default: the one named in summary.json)."),
    output: Path = typer.Option(None, "-o", "--output", help="Where to write (default: beside "
                                                             "the trajectory)."),
    fmt: str = typer.Option("png", "--format", help="png or svg."),
    dpi: int = typer.Option(150, "--dpi", min=20, max=1200),
):
    """Draw the plan view, detection, profile, 3-D and RCS figures of a result."""
    import json

    from radarplan.plot import PlotError, all_figures, read_trajectory
    from radarplan.world import build_world

    if fmt not in ("png", "svg"):
        err.print(f"--format: must be png or svg (got {fmt!r})", markup=False)
        raise typer.Exit(EXIT_BAD_INPUT)
    csv_path = result / "trajectory.csv" if result.is_dir() else result
    if scenario is None:
        summary_path = csv_path.parent / "summary.json"
        try:
            scenario = Path(json.loads(summary_path.read_text())["scenario"]["file"])
        except (OSError, ValueError, KeyError, TypeError):
            err.print(f"{summary_path}: no readable summary naming the scenario; "
                      "pass --scenario", markup=False)
            raise typer.Exit(EXIT_BAD_INPUT) from None
    s = load_or_exit(scenario)
    try:
        trajectory = read_trajectory(csv_path)
        paths = all_figures(trajectory, s, build_world(s), output or csv_path.parent, fmt, dpi)
    except PlotError as exc:
        err.print(str(exc), markup=False)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    for p in paths:
        out.print(f"wrote {p}", markup=False)


@app.command()
def batch(
    paths: list[Path] = typer.Argument(..., help="Scenario files or directories of them."),
    output: Path = typer.Option(Path("out/batch"), "-o", "--output", help="Output directory."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Scenarios solved at once."),
    timeout_s: float = typer.Option(None, "--timeout-s", min=1.0,
                                    help="Stop a scenario after this many seconds."),
    overrides: list[str] = typer.Option(None, "--set", help="key.path=value for every "
                                                            "scenario (repeatable)."),
    dask: str = typer.Option(None, "--dask", help="Address of a Dask scheduler to run on "
                                                  "(needs radarplan[dask])."),
):
    """Solve many scenarios in parallel; write summary.csv and summary.md.  Exit code 0
    when every scenario won, 1 otherwise."""
    from radarplan.batch import collect, run_batch, write_tables

    files = collect(paths)
    if not files:
        err.print("batch: no scenario files found", markup=False)
        raise typer.Exit(EXIT_BAD_INPUT)
    missing = [f for f in files if not f.is_file()]
    if missing:
        err.print(f"{missing[0]}: no such file", markup=False)
        raise typer.Exit(EXIT_BAD_INPUT)
    if dask:
        try:
            from distributed import Client
        except ImportError:
            err.print("--dask: install the extra first: pip install 'radarplan[dask]'",
                      markup=False)
            raise typer.Exit(EXIT_BAD_INPUT) from None
        try:
            with Client(dask, timeout=30) as client:
                results = run_batch(files, output, jobs, timeout_s, overrides or [],
                                    client.submit)
        except OSError as exc:
            err.print(f"--dask: cannot reach the scheduler at {dask} ({exc})", markup=False)
            raise typer.Exit(EXIT_NO_PLAN) from None
    else:
        results = run_batch(files, output, jobs, timeout_s, overrides or [])
    csv_path, md_path = write_tables(results, output)
    for r in results:
        out.print(f"{r.exit_status:>10}  {r.scenario}  {r.message}", markup=False)
    out.print(f"wrote {csv_path} and {md_path}", markup=False)
    raise typer.Exit(ExitCode.WON if all(r.verdict == "won" for r in results)
                     else ExitCode.NOT_ALL_WON)


def _weight_grid(items: list[str]) -> dict[str, list[float]]:
    """``--weight NAME=v1,v2`` items as term name -> values."""
    values: dict[str, list[float]] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        try:
            numbers = [float(v) for v in text.split(",") if v.strip()]
        except ValueError:
            numbers = []
        if not sep or name not in TERMS or not numbers or any(not v >= 0 for v in numbers):
            err.print(f"--weight: give TERM=v1,v2,... with TERM one of {', '.join(TERMS)} and "
                      f"non-negative numbers (got {item!r})", markup=False)
            raise typer.Exit(EXIT_BAD_INPUT)
        values[name] = numbers
    return values


@app.command()
def sweep(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    weight: list[str] = typer.Option(
        None, "--weight", help="TERM=v1,v2,... weights of one objective term (repeatable; "
        f"terms: {', '.join(TERMS)}; terms not given weigh 0). Default: time=0,1 "
        "stealth_pd=0,1 fuel=1."),
    output: Path = typer.Option(Path("out/sweep"), "-o", "--output", help="Output directory."),
    jobs: int = typer.Option(1, "--jobs", min=1,
                             help="Points solved at once; 1 seeds each from the last."),
    timeout_s: float = typer.Option(None, "--timeout-s", min=1.0,
                                    help="Per point, with --jobs > 1 or --dask."),
    dask: str = typer.Option(None, "--dask", help="Address of a Dask scheduler."),
):
    """Solve a grid of objective weights; write sweep.csv, sweep.md and a Pareto-front
    figure with the dominated plans marked."""
    import json

    from radarplan.batch import run_one
    from radarplan.sweep import SweepPoint, grid, label, mark_dominated, run_sequential, write
    from radarplan.world import build_world

    values = _weight_grid(weight or ["time=0,1", "stealth_pd=0,1", "fuel=1"])
    try:
        weights = grid(values)
    except ValueError as exc:
        err.print(f"sweep: {exc}", markup=False)
        raise typer.Exit(EXIT_BAD_INPUT) from None
    s = load_or_exit(scenario)
    if jobs == 1 and not dask:
        with LiveReporter(err) as live:
            points = run_sequential(scenario, s, build_world(s), weights, output, live)
    else:
        def job(w, submit=None):
            sets = ["objective.preset=null", f"objective.weights={json.dumps(w)}"]
            args = (scenario, output / label(w), timeout_s, sets)
            return submit(run_one, *args) if submit else run_one(*args)

        if dask:
            from distributed import Client
            with Client(dask, timeout=30) as client:
                results = [f.result() for f in [job(w, client.submit) for w in weights]]
        else:
            from concurrent.futures import ThreadPoolExecutor
            with ThreadPoolExecutor(max_workers=jobs) as pool:
                results = list(pool.map(job, weights))
        points = []
        for w, r in zip(weights, results, strict=True):
            path = output / label(w) / "summary.json"
            if r.verdict != "none" and path.exists():
                d = json.loads(path.read_text())
                points.append(SweepPoint(w, r.verdict, d["objective"]["terms"]))
            else:
                points.append(SweepPoint(w, "none", message=r.message))
    mark_dominated(points)
    for path in write(points, output, s.name):
        out.print(f"wrote {path}", markup=False)
    front = sum(not p.dominated for p in points)
    out.print(f"{front} of {len(points)} points on the front", markup=False)


class LiveReporter:
    """One status line on stderr: stage, IPOPT iteration, objective, infeasibility."""

    def __init__(self, console: Console):
        self.console = console
        self.status = console.status("starting")
        self.name = ""

    def __enter__(self):
        self.status.start()
        return self

    def __exit__(self, *exc):
        self.status.stop()

    def stage(self, name: str) -> None:
        self.name = name
        self.status.update(f"[bold]{name}[/bold]")

    def iteration(self, info: dict) -> None:
        self.status.update(f"[bold]{self.name}[/bold] ({info.get('stage', '')}): iteration "
                           f"{info['iteration']}, objective {info['objective']:.5g}, "
                           f"infeasibility {info.get('infeasibility', 0.0):.1e}")

    def note(self, text: str) -> None:
        self.console.print(f"  {text}", markup=False)


@app.command()
def solve(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    output: Path = typer.Option(Path("out"), "-o", "--output", help="Output directory."),
    objective: str = typer.Option(None, "--objective",
                                  help="Override the scenario's objective with a preset: "
                                       + ", ".join(PRESET_NAMES) + "."),
    no_radar_rules: bool = typer.Option(False, "--no-radar-rules",
                                        help="Plan without the radar game (warm start only), "
                                             "then judge the result against it."),
    candidates: int = typer.Option(None, "--candidates", min=1,
                                   help="Schedules to try (default: the scenario's)."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    quiet: bool = typer.Option(False, "--quiet", help="Print only the verdict line."),
    no_plots: bool = typer.Option(False, "--no-plots", help="Do not draw the figures."),
    overrides: list[str] = typer.Option(None, "--set", help="Override a scenario field, "
                                        "key.path=value (repeatable), e.g. game.p_low=0.3."),
):
    """Plan a trajectory that wins the radar game, verify it, write trajectory.csv and
    summary.json.  Exit code 0: won; 3: plan found but verification lost; 4: no feasible
    plan; 2: bad input."""
    import json

    from radarplan.io import summary, write_outputs
    from radarplan.objective import complete
    from radarplan.planner.feasibility import InfeasibleScenario, check
    from radarplan.planner.pipeline import Options, PlanningError, Reporter, plan
    from radarplan.world import build_world

    if objective is not None and objective not in PRESET_NAMES:
        err.print(f"--objective: unknown preset {objective!r} (choose one of "
                  f"{', '.join(PRESET_NAMES)})", markup=False)
        raise typer.Exit(EXIT_BAD_INPUT)
    if output.exists() and not output.is_dir():
        err.print(f"{output}: exists and is not a directory", markup=False)
        raise typer.Exit(EXIT_BAD_INPUT)
    s = load_or_exit(scenario, overrides)
    world = build_world(s)
    weights = complete(PRESETS[objective]) if objective else None
    try:
        check(s, world)
        if quiet or as_json:
            result = plan(s, world, Options(rules=not no_radar_rules, weights=weights,
                                            candidate_budget=candidates, reporter=Reporter()))
        else:
            with LiveReporter(err) as live:
                result = plan(s, world, Options(rules=not no_radar_rules, weights=weights,
                                                candidate_budget=candidates, reporter=live))
    except (InfeasibleScenario, PlanningError) as exc:
        err.print(f"{scenario}: no feasible plan: {exc}", markup=False)
        raise typer.Exit(EXIT_NO_PLAN) from None
    except Exception as exc:  # noqa: BLE001 - one line, not a traceback, for any failure
        err.print(f"{scenario}: solver failed: {type(exc).__name__}: {exc}", markup=False)
        raise typer.Exit(EXIT_NO_PLAN) from None
    data = summary(result, scenario)

    def figures(scratch: Path) -> None:
        from radarplan.plot import all_figures, read_trajectory
        all_figures(read_trajectory(scratch / "trajectory.csv"), s, world, scratch)

    try:
        write_outputs(result, output, data, extra=None if no_plots else figures)
    except OSError as exc:
        err.print(f"{output}: cannot write outputs ({exc.strerror or exc})", markup=False)
        raise typer.Exit(EXIT_NO_PLAN) from None
    v = result.verdict
    line = (f"{s.name}: {v.label} - {data['flight']['time_s']:.0f} s, "
            f"{data['flight']['distance_km']:.1f} km, {data['flight']['fuel_kg']:.1f} kg, "
            f"{v.n_exposures} exposures (longest {v.max_exposure_s:.1f} s)")
    if as_json:
        typer.echo(json.dumps(data, indent=2, default=float))
    elif quiet:
        typer.echo(line)
    else:
        out.print(f"schedule: {result.schedule.describe()}", markup=False)
        out.print(f"continuation: {' -> '.join(result.continuation) or 'none'}", markup=False)
        for reason in v.reasons:
            out.print(f"  lost: {reason}", markup=False)
        out.print(line, markup=False)
        out.print(f"wrote {output / 'trajectory.csv'}, {output / 'summary.json'}"
                  + ("" if no_plots else " and the figures"), markup=False)
    raise typer.Exit(EXIT_WON if v.won else EXIT_LOST)


if __name__ == "__main__":  # pragma: no cover
    app()
