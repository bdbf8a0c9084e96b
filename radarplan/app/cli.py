"""The ``radarplan`` command line."""

from __future__ import annotations

import enum
import math
import os
import threading
import time
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from radarplan import __version__
from radarplan.common.exit_codes import ExitCode
from radarplan.common.interrupt import STOP, Interrupted, critical, exit_code, interruptible
from radarplan.common.quiet import casadi_warnings_hidden
from radarplan.common.text import count, literal
from radarplan.inputs.objective import PRESETS, TERMS
from radarplan.results.formats import (
    EXPORT_FORMATS,
    FIGURE_FORMATS,
    MISSION_FORMATS,
    choices_help,
)

app = typer.Typer(no_args_is_help=True, pretty_exceptions_enable=False, rich_markup_mode=None,
                  context_settings={"help_option_names": ["-h", "--help"]},
                  help="Plan trajectories that win the radar game.")
Preset = enum.Enum("Preset", {name: name for name in PRESETS}, type=str)
FigureFormat = enum.Enum("FigureFormat", {f: f for f in FIGURE_FORMATS}, type=str)
ExportFormat = enum.Enum("ExportFormat", {f: f for f in EXPORT_FORMATS}, type=str)
# Neither console interprets markup, emoji codes or highlighting: what they print includes
# user text (names, descriptions, file names), which must appear as written.
out = Console(markup=False, emoji=False, highlight=False, soft_wrap=True)
err = Console(stderr=True, markup=False, emoji=False, highlight=False, soft_wrap=True)

EXIT_WON, EXIT_BAD_INPUT, EXIT_LOST, EXIT_NO_PLAN = (ExitCode.WON, ExitCode.BAD_INPUT,
                                                     ExitCode.LOST, ExitCode.NO_PLAN)


def internal_error(exc: BaseException) -> str:
    """The one line a failure of the tool itself (not of the input) prints."""
    return (f"internal error: {type(exc).__name__}: {literal(str(exc))[:300]} (this is a "
            "radarplan bug: please report it with the command, the scenario and "
            "`radarplan --version`)")


def entry() -> None:
    """The console script: the CLI, with any uncaught failure as one line, exit 70."""
    import sys

    try:
        app()
    except MemoryError:
        _say(err, "radarplan: out of memory (an input too large for this machine?)")
        sys.exit(70)
    except Exception as exc:  # noqa: BLE001 - a line, never a traceback
        _say(err, f"radarplan: {internal_error(exc)}")
        sys.exit(70)


def _version(value: bool):
    if value:
        typer.echo(f"radarplan {__version__}")
        raise typer.Exit()


@app.callback()
def main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")):
    """Plan trajectories that win the radar game."""


def _one_voice_or_exit(quiet: bool, verbose: bool) -> None:
    """-q and -v ask for opposite things: one of them, not both."""
    if quiet and verbose:
        _say(err, "-q/--quiet and -v/--verbose: choose one")
        raise typer.Exit(EXIT_BAD_INPUT)


def _say(console: Console, text: str) -> None:
    """Print one message with any user text in it shown literally."""
    console.print(literal(text))


def load_or_exit(path: Path, overrides: list[str] | None = None):
    """Load a scenario; on bad input print one line per problem and exit with code 2."""
    from radarplan.inputs.loader import ScenarioError, load_scenario
    from radarplan.physics.reach import prune_sites

    try:
        return load_scenario(path, overrides, prune_sites)
    except ScenarioError as exc:
        for problem in exc.problems:
            _say(err, str(problem))
        raise typer.Exit(EXIT_BAD_INPUT) from None


def writable_dir_or_exit(path: Path) -> None:
    """Refuse an output folder that cannot hold results, before any work is done."""
    resolved = path.resolve()
    if resolved == Path(resolved.anchor) or resolved == Path.home().resolve():
        _say(err, f"{path}: refusing to write results into {resolved}; name a folder of "
                  "their own")
        raise typer.Exit(EXIT_BAD_INPUT)
    if path.exists() and not path.is_dir():
        _say(err, f"{path}: exists and is not a directory")
        raise typer.Exit(EXIT_BAD_INPUT)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / f".radarplan-probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        _say(err, f"{path}: cannot write results there ({exc.strerror or exc})")
        raise typer.Exit(EXIT_BAD_INPUT) from None


def finite_seconds(value: float | None) -> float | None:
    if value is not None and not math.isfinite(value):
        raise typer.BadParameter("must be a finite number of seconds")
    return value


@app.command(short_help="Write a commented scenario to start from.")
def init(
    path: Path = typer.Argument(..., help="The scenario file to write (it must not exist).",
                                metavar="FILE"),
    geo: bool = typer.Option(False, "--geo", help="Sites by latitude and longitude about an "
                                                  "origin, on the 4/3 Earth."),
):
    """Write a commented scenario template that plans as it stands, to edit from there."""
    from radarplan.common.files import FileProblem, write_atomic
    from radarplan.inputs.templates import TEMPLATES

    if os.path.lexists(path):
        _say(err, f"{path}: exists; init writes a new file only")
        raise typer.Exit(EXIT_BAD_INPUT)
    text = TEMPLATES["geo" if geo else "plane"]
    try:
        write_atomic(path, lambda tmp: tmp.write_text(text))
    except FileProblem as exc:
        _say(err, str(exc))
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except OSError as exc:
        _say(err, f"{path}: cannot write ({exc.strerror or exc})")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    _say(out, f"wrote {path}; next: radarplan validate {path}")


@app.command(short_help="Print the scenario format as JSON Schema, for editors.")
def schema():
    """Print the JSON Schema of a scenario file (docs/scenario.md says how an editor uses it)."""
    import json

    from radarplan.inputs.scenario import Scenario

    typer.echo(json.dumps(Scenario.model_json_schema(), indent=2))


@app.command(short_help="Check a scenario: radars, detection ranges, route legs and the proofs.")
def validate(scenario: Path = typer.Argument(..., help="Scenario YAML file.", metavar="SCENARIO"),
             overrides: list[str] = typer.Option(None, "--set", help="Override a scenario "
                                                 "field, key.path=value (repeatable).",
                                                 metavar="KEY.PATH=VALUE")):
    """Check a scenario and print its radars' detection ranges and its route legs."""
    from radarplan.physics.world import build_world, leg_lengths_km, pd_half_ranges_km

    s = load_or_exit(scenario, overrides)
    world = build_world(s)
    _say(out, f"{s.name}: {count(len(s.radars), 'radar')}, "
              f"{count(len(s.route.waypoints), 'waypoint')}. {literal(s.description)}".rstrip())
    radars = Table(title="Radars: slant range (km) at which Pd = 0.5")
    for col in ("radar", "band", "x_km", "y_km", "-20 dBsm", "-10 dBsm", "0 dBsm"):
        radars.add_column(col, justify="right" if col not in ("radar", "band") else "left")
    for k, spec in enumerate(s.radars):
        ranges = pd_half_ranges_km(world, k)
        radars.add_row(spec.name, literal(spec.band), f"{spec.x_km:g}", f"{spec.y_km:g}",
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
    _warn_loading(scenario, s)
    _prove_or_exit(scenario, s, world)
    out.print("scenario is valid", style="green")


def _warn_loading(path: Path, s) -> None:
    """What loading did (sites pruned), and radars that cannot reach the route at all."""
    from radarplan.physics.reach import SITE_PRUNE_FRACTION, reach_excess

    for note in s.notes:
        _say(err, f"{path}: note: {note}")
    if not s.radars:
        return
    excess = reach_excess(s, s.radars)
    # A thousandth of what pruning drops: a radar this weak everywhere is no threat at all.
    blind = 1e-3 * SITE_PRUNE_FRACTION * s.game.p_low
    for spec, e in zip(s.radars, excess, strict=True):
        if e <= blind:
            _say(err, f"{path}: warning: radar {spec.name!r} cannot see anywhere the route "
                      "may fly (too far, or below the horizon); are its coordinates right "
                      "(lat and lon swapped)?")


def _prove_or_exit(path: Path, s, world) -> None:
    """The proofs ``solve`` runs before planning; exit 4 with the proof when one holds."""
    from radarplan.planning.stages.feasibility import InfeasibleScenario, check

    try:
        check(s, world)
    except InfeasibleScenario as exc:
        _say(err, f"{path}: infeasible, no plan can win: {exc}")
        raise typer.Exit(EXIT_NO_PLAN) from None


@app.command(short_help="Draw a result's figures.")
def plot(
    result: Path = typer.Argument(..., help="A trajectory.csv or a solve output directory.",
                                  metavar="PATH"),
    scenario: Path = typer.Option(None, "--scenario",
                                  help="Scenario file (default: the result's "
                                       "scenario.resolved.yaml).", metavar="PATH"),
    output: Path = typer.Option(None, "-o", "--output", help="Where to write (default: beside "
                                                             "the trajectory).", metavar="DIR"),
    fmt: FigureFormat = typer.Option("png", "--format", help=choices_help(FIGURE_FORMATS)),
    dpi: int = typer.Option(150, "--dpi", min=20, max=1200, metavar="N"),
):
    """Draw the plan view, detection, profile, 3-D and RCS figures of a result."""
    from radarplan.physics.world import build_world
    from radarplan.results.figures import PlotError, all_figures

    fmt = FigureFormat(fmt).value
    opened = _open_result(result, scenario)
    target = output or opened.folder
    try:
        paths = all_figures(opened.trajectory, opened.scenario, build_world(opened.scenario),
                            target, fmt, dpi)
    except PlotError as exc:
        _say(err, str(exc))
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except OSError as exc:
        _say(err, f"{target}: cannot write the figures ({exc.strerror or exc})")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    for p in paths:
        _say(out, f"wrote {p}")


def _open_result(result: Path, scenario: Path | None):
    """A result folder read back as a sealed record (or exit 2)."""
    from radarplan.results.reader import ResultProblem, open_result

    try:
        return open_result(result, scenario)
    except ResultProblem as exc:
        _say(err, str(exc))
        raise typer.Exit(EXIT_BAD_INPUT) from None


@app.command(short_help="Write a result as a map (KML, GeoJSON, CZML) or a mission file (QGC, MAVLink, GPX).")
def export(
    result: Path = typer.Argument(..., help="A solve output directory (or its trajectory.csv).",
                                  metavar="RESULT"),
    fmt: ExportFormat = typer.Option(..., "--format", help=choices_help(EXPORT_FORMATS)),
    output: Path = typer.Option(..., "-o", "--output",
                                help="The file to write (-: standard output).", metavar="DIR"),
    start_utc: str = typer.Option(None, "--start-utc",
                                  help="UTC time of take-off, ISO 8601 (default: when the "
                                       "plan was made, from summary.json).", metavar="START_UTC"),
    altitudes: str = typer.Option(None, "--altitudes-m",
                                  help="Coverage polygons at these altitudes, comma "
                                       "separated (default: the flight's lowest, median and "
                                       "highest).", metavar="ALTITUDES"),
    origin: str = typer.Option(None, "--origin",
                               help="LAT,LON in degrees (WGS84): where a result planned "
                                    "without an origin lies on the globe.", metavar="ORIGIN"),
    cross_track_m: float = typer.Option(100.0, "--cross-track-m", min=1.0, max=1e5,
                                        help="Mission files: a waypoint wherever the track "
                                             "strays this far sideways from the leg.",
                                        metavar="METRES"),
    vertical_m: float = typer.Option(30.0, "--vertical-m", min=1.0, max=1e5,
                                     help="Mission files: ... or this far up or down.",
                                     metavar="METRES"),
):
    """Write a result as a map (track, exposures, route, radars and coverage polygons) or
    as a mission file (the track reduced to waypoints, with altitudes and speeds)."""
    from radarplan.common.files import FileProblem, check_target, write_atomic
    from radarplan.physics.world import build_world
    from radarplan.results.export import ExportError, mission_of, write
    from radarplan.results.mission_files import WRITERS, mission_route
    from radarplan.results.reader import ResultProblem, start_time

    opened = _open_result(result, None)
    try:
        start = start_time(opened.summary, start_utc)
    except ResultProblem as exc:
        _say(err, str(exc))
        raise typer.Exit(EXIT_BAD_INPUT) from None
    levels = None
    if altitudes is not None:
        try:
            levels = [float(v) for v in altitudes.split(",") if v.strip()]
            if not levels or not all(-1e3 <= v <= 1e5 for v in levels):
                raise ValueError
        except ValueError:
            _say(err, f"--altitudes-m: needs numbers in metres, comma separated "
                      f"(got {literal(altitudes)})")
            raise typer.Exit(EXIT_BAD_INPUT) from None
    # Nothing of the result being read is written over, whatever name leads to it.
    protected = [*opened.files, *(p for p in opened.folder.iterdir() if p.is_file())]
    s = opened.scenario if origin is None else _placed_or_exit(opened.scenario, origin)
    to_stdout = str(output) == "-"
    try:
        name = ExportFormat(fmt).value
        if name in MISSION_FORMATS:
            route = mission_route(opened.trajectory, s, start, cross_track_m, vertical_m)

            def writer(tmp):
                WRITERS[name](route, tmp)
        else:
            mission = mission_of(opened.trajectory, s, build_world(s), start, levels)

            def writer(tmp):
                write(mission, name, tmp)
        if to_stdout:
            _write_stdout(writer)
            return
        check_target(output, protected)
        write_atomic(output, writer, protected)
    except ExportError as exc:
        _say(err, f"{opened.folder}: {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except FileProblem as exc:
        _say(err, f"-o {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except OSError as exc:
        _say(err, f"{output}: cannot write ({exc.strerror or exc})")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    _say(out, f"wrote {output}")


def _write_stdout(writer) -> None:
    """What ``writer(path)`` writes, on standard output (every export format is text)."""
    import sys
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "export"
        writer(path)
        sys.stdout.flush()
        sys.stdout.buffer.write(path.read_bytes())
        sys.stdout.flush()


def _placed_or_exit(s, origin: str):
    """The scenario with the origin ``--origin`` gives it; one that has its own keeps it."""
    from pydantic import ValidationError

    from radarplan.inputs.scenario import Origin

    try:
        lat, lon = (float(v) for v in origin.split(","))
        placed = Origin(lat_deg=lat, lon_deg=lon)
    except (ValueError, ValidationError):
        _say(err, f"--origin: needs LAT,LON in degrees, latitude -90..90 and longitude "
                  f"-180..180 (got {literal(origin)})")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    if s.origin is not None and (s.origin.lat_deg, s.origin.lon_deg) != (lat, lon):
        _say(err, f"--origin: the result was planned with its origin at "
                  f"{s.origin.lat_deg:g}, {s.origin.lon_deg:g}; it cannot be moved")
        raise typer.Exit(EXIT_BAD_INPUT)
    return s.model_copy(update={"origin": placed})


@app.command(short_help="Solve many scenarios; write summary.csv and summary.md.")
def batch(
    paths: list[Path] = typer.Argument(..., help="Scenario files or directories of them.",
                                       metavar="PATHS"),
    output: Path = typer.Option(Path("out/batch"), "-o", "--output", help="Output directory.",
                                metavar="DIR"),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Scenarios solved at once.", metavar="N"),
    timeout_s: float = typer.Option(None, "--timeout-s", min=1.0, callback=finite_seconds,
                                    help="Stop a scenario after this many seconds.",
                                    metavar="SECONDS"),
    overrides: list[str] = typer.Option(None, "--set", help="key.path=value for every "
                                                            "scenario (repeatable).",
                                        metavar="KEY.PATH=VALUE"),
    dask: str = typer.Option(None, "--dask", help="Address of a Dask scheduler to run on "
                                                  "(needs radarplan[dask]).", metavar="ADDRESS"),
):
    """Solve many scenarios in parallel; write summary.csv and summary.md.  Exit code 0
    when every scenario won, 1 otherwise."""
    from radarplan.app.batch import collect, end_children, run_batch, write_tables

    writable_dir_or_exit(output)
    files = collect(paths)
    if not files:
        _say(err, "batch: no scenario files found")
        raise typer.Exit(EXIT_BAD_INPUT)
    missing = [f for f in files if not f.is_file()]
    if missing:
        _say(err, f"{missing[0]}: no such file")
        raise typer.Exit(EXIT_BAD_INPUT)
    started = time.perf_counter()

    def report(r) -> None:
        _say(out, f"[{time.perf_counter() - started:7.1f} s] {r.exit_status:>10}  "
                  f"{r.scenario}  {r.message}")

    def at_work(running) -> None:
        _say(err, f"[{time.perf_counter() - started:7.1f} s] at work: " +
             ", ".join(f"{path} ({seconds:.0f} s)" for path, seconds in running))

    if dask:
        try:
            from distributed import Client
        except ImportError:
            _say(err, "--dask: install the extra first: pip install 'radarplan[dask]'")
            raise typer.Exit(EXIT_BAD_INPUT) from None
        try:
            with Client(dask, timeout=30) as client:
                results = run_batch(files, output, jobs, timeout_s, overrides or [],
                                    client.submit, on_done=report)
        except OSError as exc:
            err.print(f"--dask: cannot reach the scheduler at {dask} ({exc})")
            raise typer.Exit(EXIT_NO_PLAN) from None
    else:
        with interruptible(on_signal=end_children):
            results = run_batch(files, output, jobs, timeout_s, overrides or [],
                                on_done=report, on_wait=at_work)
        if STOP.is_set():
            _say(err, "batch: interrupted; the solves running were ended")
            raise typer.Exit(exit_code())
    csv_path, md_path = write_tables(results, output)
    won = sum(r.verdict == "won" for r in results)
    _say(out, f"{won} of {count(len(results), 'scenario')} won; wrote {csv_path} and {md_path}")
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
        if not sep or name not in TERMS or not numbers or any(not 0 <= v < math.inf for v in numbers):
            _say(err, f"--weight: give TERM=v1,v2,... with TERM one of {', '.join(TERMS)} and "
                      f"non-negative numbers (got {item!r})")
            raise typer.Exit(EXIT_BAD_INPUT)
        values[name] = numbers
    return values


def _sweep_in_processes(scenario: Path, weights: list[dict], output: Path, jobs: int,
                        timeout_s: float | None, dask: str | None) -> list:
    """Each point its own ``radarplan solve`` (in worker threads' processes, or on Dask)."""
    import json

    from radarplan.app.batch import run_one
    from radarplan.app.sweep import SweepPoint, label

    def job(w, submit=None):
        sets = ["objective.preset=null", f"objective.weights={json.dumps(w)}"]
        args = (scenario, output / label(w), timeout_s, sets)
        return submit(run_one, *args) if submit else run_one(*args, jobs)

    if dask:
        from distributed import Client
        with Client(dask, timeout=30) as client:
            results = [f.result() for f in [job(w, client.submit) for w in weights]]
    else:
        from concurrent.futures import ThreadPoolExecutor

        from radarplan.app.batch import end_children
        with interruptible(on_signal=end_children), \
                ThreadPoolExecutor(max_workers=jobs) as pool:
            results = list(pool.map(job, weights))
        if STOP.is_set():
            _say(err, "sweep: interrupted; the solves running were ended")
            raise typer.Exit(exit_code())
    points = []
    for w, r in zip(weights, results, strict=True):
        path = output / label(w) / "summary.json"
        if r.verdict != "none" and path.exists():
            d = json.loads(path.read_text())
            points.append(SweepPoint(w, r.verdict, d["objective"]["terms"]))
        else:
            points.append(SweepPoint(w, "none", message=r.message))
    return points


@app.command(short_help="Solve a grid of objective weights; write the Pareto table and figure.")
def sweep(
    scenario: Path = typer.Argument(..., help="Scenario YAML file.", metavar="SCENARIO"),
    weight: list[str] = typer.Option(
        None, "--weight", help="TERM=v1,v2,... weights of one objective term (repeatable; "
        f"terms: {', '.join(TERMS)}; terms not given weigh 0). Default: time=0,1 "
        "stealth_pd=0,1 fuel=1.", metavar="WEIGHT"),
    output: Path = typer.Option(Path("out/sweep"), "-o", "--output", help="Output directory.",
                                metavar="DIR"),
    jobs: int = typer.Option(1, "--jobs", min=1,
                             help="Points solved at once; 1 seeds each from the last.",
                             metavar="N"),
    timeout_s: float = typer.Option(None, "--timeout-s", min=1.0, callback=finite_seconds,
                                    help="Per point, with --jobs > 1 or --dask.",
                                    metavar="SECONDS"),
    dask: str = typer.Option(None, "--dask", help="Address of a Dask scheduler.", metavar="ADDRESS"),
):
    """Solve a grid of objective weights; write sweep.csv, sweep.md and a Pareto-front
    figure with the dominated plans marked."""

    from radarplan.app.sweep import grid, mark_dominated, run_sequential, write
    from radarplan.physics.world import build_world

    values = _weight_grid(weight or ["time=0,1", "stealth_pd=0,1", "fuel=1"])
    try:
        weights = grid(values)
    except ValueError as exc:
        _say(err, f"sweep: {exc}")
        raise typer.Exit(EXIT_BAD_INPUT) from None
    writable_dir_or_exit(output)
    s = load_or_exit(scenario)
    if jobs == 1 and not dask:
        try:
            with interruptible(), LiveReporter(err) as live:
                points = run_sequential(scenario, s, build_world(s), weights, output, live)
        except Interrupted:
            _say(err, "sweep: interrupted")
            raise typer.Exit(exit_code()) from None
    else:
        points = _sweep_in_processes(scenario, weights, output, jobs, timeout_s, dask)
    mark_dominated(points)
    for path in write(points, output, s.name):
        _say(out, f"wrote {path}")
    front = sum(not p.dominated for p in points)
    _say(out, f"{front} of {len(points)} points on the front")


class LiveReporter:
    """Progress on stderr.  On a terminal: a live line with the elapsed time, the stage and
    IPOPT's iteration, objective and infeasibility, and one lasting line per finished
    stage.  Piped: the same as plain timestamped lines, an iteration line at most every
    PLAIN_EVERY_S seconds, so a log shows what the planner is doing.  A heartbeat says
    so too when one IPOPT iteration or one build outlasts that (IPOPT runs without the
    GIL, so a thread can speak meanwhile)."""

    PLAIN_EVERY_S = 5.0

    def __init__(self, console: Console, verbose: bool = False):
        self.console, self.verbose = console, verbose
        self.live = console.is_terminal
        self.status = console.status("starting") if self.live else None
        self.name, self.count, self.started = "", 0, time.perf_counter()
        self.last_plain = 0.0
        self.last_said = self.last_news = self.started   # a line printed; a stage or iterate
        self.doing = "starting"
        self.lock = threading.RLock()
        self.done = threading.Event()
        self.beat = threading.Thread(target=self._heartbeat, daemon=True)

    def __enter__(self):
        if self.status:
            self.status.start()
        self.beat.start()
        return self

    def __exit__(self, *exc):
        self.done.set()
        self.beat.join()
        if self.status:
            self.status.stop()

    def _heartbeat(self) -> None:
        while not self.done.wait(min(0.5, self.PLAIN_EVERY_S / 4)):
            with self.lock:
                now = time.perf_counter()
                if now - self.last_news < self.PLAIN_EVERY_S:
                    continue
                text = f"{self.doing}; still at work {now - self.last_news:.0f} s later"
                if self.status:
                    self.status.update(f"{self._clock()} {literal(text)}")
                elif now - self.last_said >= self.PLAIN_EVERY_S:
                    self._line(text)

    def _clock(self) -> str:
        return f"[{time.perf_counter() - self.started:7.1f} s]"

    def _line(self, text: str) -> None:
        with self.lock:
            self.last_said = time.perf_counter()
            _say(self.console, f"{self._clock()} {text}")

    def _news(self, doing: str) -> None:
        with self.lock:
            self.last_news, self.doing = time.perf_counter(), doing

    def stage(self, name: str) -> None:
        self.name = name
        self.count += 1
        self._news(f"stage {self.count}: {name}")
        if self.status:
            self.status.update(f"{self._clock()} stage {self.count}: {literal(name)}")
        else:
            self._line(f"stage {self.count}: {name}")

    def iteration(self, info: dict) -> None:
        # A worker's iteration says itself where it is (its work and stage).
        where = info.get("where") or f"stage {self.count}: {self.name} ({info.get('stage', '')})"
        text = (f"{where}: iteration {info['iteration']}, objective "
                f"{info['objective']:.5g}, infeasibility {info.get('infeasibility', 0.0):.1e}")
        self._news(f"{where}: after iteration {info['iteration']}")
        now = time.perf_counter()
        if self.status:
            self.status.update(f"{self._clock()} {literal(text)}")
        if (not self.live and now - self.last_plain >= self.PLAIN_EVERY_S) or \
                (self.verbose and info["iteration"] % 10 == 0):
            self.last_plain = now
            self._line(text)

    def finished(self, record) -> None:
        work = f", {count(record.iterations, 'iteration')}" if record.iterations else ""
        status = f", {record.status}" if record.status else ""
        self._line(f"done: {record.name} in {record.wall_s:.1f} s{work}{status}")

    def note(self, text: str) -> None:
        self._line(text)

    def stopped(self) -> bool:
        return STOP.is_set()


class QuietReporter:
    """Shows nothing; stops when the user interrupts."""

    def __enter__(self):
        return self

    def __exit__(self, *exc): ...

    def stage(self, name: str) -> None: ...

    def iteration(self, info: dict) -> None: ...

    def note(self, text: str) -> None: ...

    def finished(self, record) -> None: ...

    def stopped(self) -> bool:
        return STOP.is_set()


@app.command(short_help="Fly the mission, re-planning in flight as threats appear.")
def simulate(
    scenario: Path = typer.Argument(..., help="Scenario YAML file (with threats:).",
                                    metavar="SCENARIO"),
    output: Path = typer.Option(None, "-o", "--output",
                                help="Result folder, replaced whole (default: out/NAME-flown).",
                                metavar="DIR"),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="Print only the verdict line."),
    verbose: bool = typer.Option(False, "-v", "--verbose",
                                 help="Also show IPOPT's progress and CasADi's warnings."),
    no_plots: bool = typer.Option(False, "--no-plots", help="Do not draw the figure."),
    overrides: list[str] = typer.Option(None, "--set", help="Override a scenario field, "
                                        "key.path=value (repeatable).", metavar="KEY.PATH=VALUE"),
    real_time: bool = typer.Option(False, "--real-time", help="Charge each re-plan the wall "
                                   "time it takes here, not its counted work (the same on "
                                   "any machine): replan.clock=wall."),
):
    """Fly the mission: plan against the radars known at take-off, and re-plan in flight
    when each threat appears.  Writes the flown trajectory.csv, replans.csv, summary.json
    and mission.png.  Exit code 0: the flown mission won; 3: it lost; 4: no plan at
    take-off; 2: bad input."""
    from radarplan.app.simulate import simulate as fly

    _one_voice_or_exit(quiet, verbose)
    overrides = [*(overrides or []), *(["replan.clock=wall"] if real_time else [])]
    s = load_or_exit(scenario, overrides or None)
    output = output or Path("out") / f"{s.name}-flown"
    _mission_command(scenario, s, output, quiet, no_plots, overrides,
                     lambda reporter: fly(s, reporter), "no plan at take-off", verbose)


@app.command(short_help="Re-plan a stored result once, from --at-s, against new threats.")
def replan(
    result: Path = typer.Argument(..., help="A result folder (radarplan solve or simulate).",
                                  metavar="RESULT"),
    at_s: float = typer.Option(..., "--at-s", callback=finite_seconds,
                               help="Mission time to re-plan from (s).", metavar="SECONDS"),
    threat: list[str] = typer.Option(..., "--threat", help="A threat learnt of at --at-s: a "
                                     "YAML file, or an inline mapping like '{name: T1, "
                                     "x_km: 40, y_km: 0, detection: {range_km: 12, "
                                     "rcs_dbsm: -20, pd: 0.2}}' (repeatable).", metavar="THREAT"),
    output: Path = typer.Option(None, "-o", "--output",
                                help="Result folder, replaced whole (default: RESULT-replan).",
                                metavar="DIR"),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="Print only the verdict line."),
    verbose: bool = typer.Option(False, "-v", "--verbose",
                                 help="Also show IPOPT's progress and CasADi's warnings."),
    no_plots: bool = typer.Option(False, "--no-plots", help="Do not draw the figure."),
):
    """Re-plan a stored plan once, from its state at --at-s, against the radars known then
    and new threats; write the flight (the stored plan until then, the re-plan after if it
    won), replans.csv, summary.json and mission.png.  Exit code 0: the flight won; 3: it
    lost; 4: no re-plan; 2: bad input."""
    from radarplan.app.simulate import replan_stored

    _one_voice_or_exit(quiet, verbose)
    if not result.is_dir():
        _say(err, f"{result}: not a result folder")
        raise typer.Exit(EXIT_BAD_INPUT)
    opened = _open_result(result, None)
    scenario_path = opened.folder / "scenario.resolved.yaml"
    s, columns = opened.scenario, opened.trajectory.columns
    end = float(columns["time_s"][-1])
    if not 0.0 <= at_s < end:
        _say(err, f"--at-s: {at_s:g} s is not within the stored flight (0 to {end:.1f} s)")
        raise typer.Exit(EXIT_BAD_INPUT)
    _state_in_envelope_or_exit(opened, at_s)
    threats = [_threat_or_exit(text, at_s, k) for k, text in enumerate(threat)]
    _threats_fit_or_exit(s, threats)
    output = output or result.parent / f"{result.name}-replan"
    _mission_command(scenario_path, s, output, quiet, no_plots, None,
                     lambda reporter: replan_stored(s, columns, at_s, threats, reporter),
                     "no re-plan", verbose)


def _state_in_envelope_or_exit(opened, at_s: float) -> None:
    """A re-plan starts from the stored state at ``at_s``: it must be one the aircraft
    can be in (speed, altitude, flight-path angle within its limits)."""
    import numpy as np

    from radarplan.planning.verify import BOUND_SLACK

    c, u = opened.trajectory.columns, opened.scenario.uav
    t = c["time_s"]
    for column, lo, hi in (("v_mps", u.speed_min_mps, u.speed_max_mps),
                           ("h_m", u.altitude_min_m, u.altitude_max_m),
                           ("gamma_deg", u.gamma_min_deg, u.gamma_max_deg)):
        value = float(np.interp(at_s, t, c[column]))
        slack = BOUND_SLACK * (hi - lo)
        if not lo - slack <= value <= hi + slack:
            _say(err, f"{opened.csv_path}: {column} {value:g} at --at-s {at_s:g} s lies "
                      f"outside the aircraft's limits {lo:g}..{hi:g}; cannot re-plan from it")
            raise typer.Exit(EXIT_BAD_INPUT)


def _threat_or_exit(text: str, at_s: float, k: int):
    """One --threat: a YAML file or an inline mapping, validated as a threat that
    appears at ``at_s`` unless it says otherwise."""
    from radarplan.inputs.loader import ScenarioError, load_threat

    try:
        spec = load_threat(text, f"--threat {k + 1}", at_s)
    except ScenarioError as exc:
        for problem in exc.problems:
            _say(err, str(problem))
        raise typer.Exit(EXIT_BAD_INPUT) from None
    if spec.altitude_m is None:
        spec.altitude_m = 0.0
    return spec


def _threats_fit_or_exit(s, threats) -> None:
    """The scenario's own checks (unique names, pd above pfa, times in order, no threat
    on a route point) on the given threats: each problem they add, named by its
    --threat where it is one threat's."""
    from radarplan.inputs.scenario import cross_checks

    stored = len(s.threats)
    before = set(cross_checks(s))
    for loc, message in cross_checks(s.model_copy(update={"threats": [*s.threats, *threats]})):
        if (loc, message) in before:
            continue
        if loc[:1] == ("threats",) and len(loc) > 1 and loc[1] >= stored:
            field = ".".join(str(p) for p in loc[2:]) or "threat"
            _say(err, f"--threat {loc[1] - stored + 1}: {field}: {literal(message)}")
        else:
            _say(err, f"--threat: {'.'.join(map(str, loc))}: {literal(message)}")
        raise typer.Exit(EXIT_BAD_INPUT)


def _mission_command(scenario_path: Path, s, output: Path, quiet: bool, no_plots: bool,
                     overrides, run, failure: str, verbose: bool = False):
    """Run ``run(reporter)`` -> Mission, write its result folder, print, exit."""
    from radarplan.planning.stages.pipeline import PlanningError
    from radarplan.results.writer import OutputError, claim, summary, write_outputs

    writable_dir_or_exit(output.parent)
    try:
        lock = claim(output)
    except OutputError as exc:
        _say(err, str(exc))
        raise typer.Exit(EXIT_BAD_INPUT) from None
    try:
        reporter = QuietReporter() if quiet else LiveReporter(err, verbose)
        try:
            with interruptible(), reporter, casadi_warnings_hidden(show=verbose):
                mission = run(reporter)
        except Interrupted:
            _say(err, f"{scenario_path}: interrupted; nothing written")
            raise typer.Exit(exit_code()) from None
        except PlanningError as exc:
            _say(err, f"{scenario_path}: {failure}: {exc}")
            raise typer.Exit(EXIT_NO_PLAN) from None
        except Exception as exc:  # noqa: BLE001 - one line, not a traceback, for any failure
            _say(err, f"{scenario_path}: {internal_error(exc)}")
            raise typer.Exit(EXIT_NO_PLAN) from None
        data = summary(mission.as_plan(), scenario_path, overrides)
        data["mission"] = {"replans": [vars(r) for r in mission.replans],
                           "warnings": mission.warnings,
                           "plans_flown": [{"from_s": f.start_s, "kind": f.kind, "schedule":
                                            f.plan.schedule.describe()} for f in mission.flown]}

        def extras(folder: Path) -> None:
            from radarplan.app.simulate import write_replans
            write_replans(mission, folder / "replans.csv")
            if not no_plots:
                from radarplan.results.figures import mission_view
                mission_view(mission, folder)

        try:
            with critical():
                write_outputs(mission.as_plan(), output, data, extra=extras)
        except OSError as exc:
            _say(err, f"{output}: cannot write outputs ({exc.strerror or exc})")
            raise typer.Exit(EXIT_BAD_INPUT) from None
    finally:
        lock.close()
    _print_mission(mission, s, data, scenario_path, output, quiet)
    raise typer.Exit(EXIT_WON if mission.verdict.won else EXIT_LOST)


def _print_mission(mission, s, data: dict, scenario_path: Path, output: Path,
                   quiet: bool) -> None:
    for warning in mission.warnings:
        _say(err, f"{scenario_path}: warning: {warning}")
    v = mission.verdict
    if not quiet:
        for r in mission.replans:
            _say(out, f"{r.event} at {r.at_s:g} s: re-plan from {r.from_s:.1f} s in "
                      f"{r.latency_s:.2f} s, {r.verdict}, "
                      f"{'flown' if r.adopted else 'not flown'}" + (f" ({r.note})" if r.note
                                                                    else ""))
        for reason in v.reasons:
            _say(out, f"  lost: {reason}")
    _say(out, f"{s.name}: flown mission {v.label} - {data['flight']['time_s']:.0f} s, "
              f"{data['flight']['distance_km']:.1f} km, {count(len(mission.replans), 're-plan')}, "
              f"{count(v.n_exposures, 'exposure')} (longest {v.max_exposure_s:.1f} s)")
    if not quiet:
        _say(out, f"wrote {output}")


@app.command(short_help="Plan a trajectory that wins the radar game, verify it, write the result.")
def solve(
    scenario: Path = typer.Argument(..., help="Scenario YAML file.", metavar="SCENARIO"),
    output: Path = typer.Option(None, "-o", "--output",
                                help="Result folder, replaced whole (default: out/NAME).",
                                metavar="DIR"),
    objective: Preset = typer.Option(None, "--objective",
                                     help="Override the scenario's objective with a preset."),
    no_radar_rules: bool = typer.Option(False, "--no-radar-rules",
                                        help="Plan without the radar game (the no-rules solve), "
                                             "then judge the result against it."),
    candidates: int = typer.Option(None, "--candidates", min=1,
                                   help="Schedules to try (default: the scenario's).", metavar="N"),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="Print only the verdict line."),
    verbose: bool = typer.Option(False, "-v", "--verbose",
                                 help="Also log every tenth IPOPT iteration."),
    no_plots: bool = typer.Option(False, "--no-plots", help="Do not draw the figures."),
    overrides: list[str] = typer.Option(None, "--set", help="Override a scenario field, "
                                        "key.path=value (repeatable), e.g. game.p_low=0.3.",
                                        metavar="KEY.PATH=VALUE"),
):
    """Plan a trajectory that wins the radar game, verify it, write trajectory.csv and
    summary.json.  Exit code 0: won; 3: plan found but verification lost; 4: no feasible
    plan; 2: bad input."""
    import json

    from radarplan.inputs.objective import complete
    from radarplan.planning.stages.pipeline import Options
    from radarplan.results.writer import OutputError, claim, summary

    def fail(code: int, message: str):
        if as_json:
            typer.echo(json.dumps({"error": literal(message), "exit_code": int(code)}))
        else:
            _say(err, message)
        raise typer.Exit(code)

    _one_voice_or_exit(quiet, verbose)
    objective = None if objective is None else Preset(objective).value
    s = load_or_exit(scenario, overrides)
    output = output or Path("out") / s.name
    writable_dir_or_exit(output.parent)
    try:
        lock = claim(output)
    except OutputError as exc:
        fail(EXIT_BAD_INPUT, str(exc))
    try:
        options = Options(rules=not no_radar_rules,
                          weights=complete(PRESETS[objective]) if objective else None,
                          candidate_budget=candidates,
                          reporter=QuietReporter() if quiet or as_json
                          else LiveReporter(err, verbose))
        result = _plan_or_fail(s, scenario, options, verbose, fail)
        data = summary(result, scenario, overrides)
        problems = _write_result(result, output, data, not no_plots, fail)
    finally:
        lock.close()
    for problem in problems:
        _say(err, f"{output}: {problem}")
    _print_outcome(result, data, output, as_json, quiet, no_plots)
    raise typer.Exit(EXIT_WON if result.verdict.won else EXIT_LOST)


def _plan_or_fail(s, scenario: Path, options, verbose: bool, fail):
    """The proofs, then the plan; any failure is ``fail``'s one line and exit code."""
    from radarplan.physics.world import build_world
    from radarplan.planning.stages.feasibility import InfeasibleScenario, check
    from radarplan.planning.stages.pipeline import PlanningError, plan

    try:
        world = build_world(s)
        check(s, world)
        with interruptible(), options.reporter, casadi_warnings_hidden(show=verbose):
            return plan(s, world, options)
    except Interrupted:
        fail(exit_code(), f"{scenario}: interrupted; nothing written")
    except InfeasibleScenario as exc:
        fail(EXIT_NO_PLAN, f"{scenario}: infeasible, no plan can win: {exc}")
    except PlanningError as exc:
        fail(EXIT_NO_PLAN, f"{scenario}: {exc}")
    except Exception as exc:  # noqa: BLE001 - one line, not a traceback, for any failure
        fail(EXIT_NO_PLAN, f"{scenario}: {internal_error(exc)}")


def _write_result(result, output: Path, data: dict, figures: bool, fail) -> list[str]:
    """Write the result folder; what went wrong with the figures (they are not fatal)."""
    from radarplan.results.writer import write_outputs

    problems: list[str] = []

    def draw(folder: Path) -> None:
        from radarplan.results.figures import figures_of
        try:
            figures_of(folder, result.scenario, result.world)
        except Exception as exc:  # noqa: BLE001
            problems.append(f"figures not drawn: {type(exc).__name__}: {exc}")

    try:
        with critical():
            write_outputs(result, output, data, extra=draw if figures else None)
    except OSError as exc:
        fail(EXIT_BAD_INPUT, f"{output}: cannot write outputs ({exc.strerror or exc})")
    return problems


def _print_outcome(result, data: dict, output: Path, as_json: bool, quiet: bool,
                   no_plots: bool) -> None:

    v = result.verdict
    line = (f"{result.scenario.name}: {v.label} - {data['flight']['time_s']:.0f} s, "
            f"{data['flight']['distance_km']:.1f} km, {data['flight']['fuel_kg']:.1f} kg, "
            f"{count(v.n_exposures, 'exposure')} (longest {v.max_exposure_s:.1f} s)")
    if as_json:
        from radarplan.common.files import json_text
        typer.echo(json_text(data))
    elif quiet:
        typer.echo(line)
    else:
        _say(out, f"schedule: {result.schedule.describe()}")
        _say(out, f"continuation: {' -> '.join(result.continuation) or 'none'}")
        for reason in v.reasons:
            _say(out, f"  lost: {reason}")
        _say(out, line)
        drawn = not no_plots and any(output.glob("plan_view.*"))
        _say(out, f"wrote {output}" + (" with the figures" if drawn else ""))


if __name__ == "__main__":  # pragma: no cover
    entry()
