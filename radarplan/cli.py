"""The ``radarplan`` command line."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from radarplan import __version__

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Plan trajectories that win the radar game.")
out = Console()
err = Console(stderr=True, highlight=False, soft_wrap=True)

EXIT_BAD_INPUT = 2


def _version(value: bool):
    if value:
        typer.echo(f"radarplan {__version__}")
        raise typer.Exit()


@app.callback()
def main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")):
    """Plan trajectories that win the radar game."""


def load_or_exit(path: Path):
    """Load a scenario; on bad input print one line per problem and exit with code 2."""
    from radarplan.loader import ScenarioError, load_scenario

    try:
        return load_scenario(path)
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
    for spec, radar in zip(s.radars, world.radars, strict=True):
        ranges = pd_half_ranges_km(radar)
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


if __name__ == "__main__":  # pragma: no cover
    app()
