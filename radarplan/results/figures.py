"""Figures of a plan in the paper's conventions (Sec. 5), drawn from trajectory.csv.

Headless (Agg); one function per figure, each returning its file path; file names are
fixed (``plan_view.png`` ...) so reruns overwrite rather than accumulate.
"""

from __future__ import annotations

import functools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from radarplan.inputs.scenario import PhaseKind, Scenario  # noqa: E402
from radarplan.physics.models.radar import db_to_linear  # noqa: E402
from radarplan.physics.world import World  # noqa: E402
from radarplan.planning.verify import exposure_intervals, radar_tracks  # noqa: E402
from radarplan.results.reader import Trajectory  # noqa: E402

FIGURES = ("plan_view", "detection", "profile", "view_3d", "rcs_polar")


class PlotError(Exception):
    """The result cannot be plotted (missing or malformed file)."""


def read_trajectory(path: Path) -> Trajectory:
    """A trajectory.csv this tool wrote (a fresh result folder's), checked whole."""
    from radarplan.common.files import FileProblem, read_bytes
    from radarplan.results.reader import MAX_TRAJECTORY_BYTES, ResultProblem, parse_trajectory

    try:
        return parse_trajectory(read_bytes(path, MAX_TRAJECTORY_BYTES), path)
    except (FileProblem, ResultProblem) as exc:
        raise PlotError(str(exc)) from None


def _literal_text(figure):
    """Draw with mathtext off: labels carry user text, where '$' is not a formula."""
    @functools.wraps(figure)
    def draw(*args, **kwargs):
        with plt.rc_context({"text.parse_math": False}):
            return figure(*args, **kwargs)
    return draw


def _save(fig, out_dir: Path, name: str, fmt: str, dpi: int) -> Path:
    path = out_dir / f"{name}.{fmt}"
    fig.savefig(path, format=fmt, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return path


def kind_segments(tr: Trajectory) -> list[tuple[str, slice]]:
    """Runs of samples of one phase kind, each overlapping the next by one sample."""
    kinds = tr["phase_kind"]
    out, start = [], 0
    for i in range(1, kinds.size + 1):
        if i == kinds.size or kinds[i] != kinds[start]:
            out.append((str(kinds[start]), slice(start, min(i + 1, kinds.size))))
            start = i
    return out


@_literal_text
def plan_view(tr: Trajectory, scenario: Scenario, world: World, out_dir: Path,
              fmt: str = "png", dpi: int = 150) -> Path:
    fig, ax = plt.subplots(figsize=(8, 7))
    x, y = tr["x_km"], tr["y_km"]
    labels = _Labels(ax)
    pts = scenario.route.points()
    xs = [p.x_km for p in pts] + [r.x_km for r in scenario.radars] + list(x)
    ys = [p.y_km for p in pts] + [r.y_km for r in scenario.radars] + list(y)
    altitude = float(np.median(tr["h_m"]))
    _terrain(ax, world)
    everywhere = _coverage(ax, world, scenario, (min(xs), max(xs), min(ys), max(ys)), altitude)
    _lines_of_sight(ax, tr, scenario, fig)
    for kind, sl in kind_segments(tr):
        style = {PhaseKind.EXPOSURE: dict(color="red", lw=3.0),
                 PhaseKind.STEALTH: dict(color="tab:blue", lw=1.2)}
        ax.plot(x[sl], y[sl], **style.get(kind, dict(color="dimgrey", lw=1.2)))
    _time_ticks(ax, tr, labels)
    for spec in scenario.radars:
        ax.plot(spec.x_km, spec.y_km, marker="D", color="black", ms=8, zorder=5)
        labels.place(f"{spec.name} ({spec.band})" if spec.band else spec.name,
                     (spec.x_km, spec.y_km))
    for k, p in enumerate(pts):
        last = k == len(pts) - 1
        ax.plot(p.x_km, p.y_km, marker="^" if last else "o", ms=10, mfc="white",
                mec="black", zorder=6)
        labels.place(p.name, (p.x_km, p.y_km), weight="bold")
    _track_labels(ax, tr, scenario, labels)
    ax.plot([], [], color="red", lw=3, label="exposure phase")
    ax.plot([], [], color="tab:blue", lw=1.2, label="stealth phase")
    ax.plot([], [], color="black", lw=1.0, label=f"network Pd = p_low, quietest aspect "
                                                    f"({altitude:.0f} m)")
    ax.plot([], [], color="black", lw=1.0, ls=":", label="network Pd = p_low, loudest aspect"
            + (" (beyond the figure: covered everywhere shown)" if everywhere else ""))
    return _finish_map(fig, ax, f"{scenario.name}: plan view", out_dir, "plan_view", fmt, dpi)


def _finish_map(fig, ax, title: str, out_dir: Path, name: str, fmt: str, dpi: int) -> Path:
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7)
    return _save(fig, out_dir, name, fmt, dpi)


def _terrain(ax, world: World) -> None:
    """Ground contours every few hundred metres, under everything else."""
    dem = world.terrain
    if dem is None or np.ptp(dem.z) <= 0:
        return
    step = max(50.0, float(np.ptp(dem.z)) / 8.0)
    step = min(m * 10 ** e for e in range(1, 5) for m in (1, 2, 5) if m * 10 ** e >= step)
    levels = np.arange(np.ceil(dem.z.min() / step) * step, dem.z.max(), step)
    ax.contour(dem.xs / 1e3, dem.ys / 1e3, dem.z.T, levels=levels, colors="sienna",
               linewidths=0.5, alpha=0.6, zorder=0)
    ax.plot([], [], color="sienna", lw=0.5, label=f"ground, every {step:g} m")


def _coverage(ax, world: World, scenario: Scenario, extent, altitude_m: float) -> bool:
    """Where the network sees the aircraft with Pd above p_low, at the quietest and at the
    loudest aspect, at the flight's median altitude: the coverage that decides the game."""
    if not world.radars:
        return False
    x_lo, x_hi, y_lo, y_hi = extent
    # Square, since the axes are equal: the contours reach every edge of the figure.
    half = 0.65 * max(x_hi - x_lo, y_hi - y_lo, 10.0)
    cx, cy = 0.5 * (x_lo + x_hi), 0.5 * (y_lo + y_hi)
    box_m = tuple(1e3 * v for v in (cx - half, cx + half, cy - half, cy + half))
    levels = world.rcs.dbsm_at(np.arange(0.0, 360.0, 0.1))
    p_low = scenario.game.p_low
    loud_everywhere = False
    for dbsm, style in ((levels.min(), "-"), (levels.max(), ":")):
        gx, gy, pd = world.network_pd_grid(box_m, altitude_m, float(db_to_linear(dbsm)))
        gx, gy = gx / 1e3, gy / 1e3
        if style == "-":
            ax.contourf(gx, gy, pd, levels=[p_low, 1.0], colors=["0.85"], alpha=0.6, zorder=0)
        loud_everywhere = style == ":" and bool(pd.min() > p_low)
        ax.contour(gx, gy, pd, levels=[p_low], colors="black", linestyles=style,
                   linewidths=1.0, zorder=1)
    return loud_everywhere


def _time_ticks(ax, tr: Trajectory, labels) -> None:
    """Dots along the flown path every 'round' interval, about ten of them, labelled."""
    span = tr.t[-1] - tr.t[0]
    if span <= 0:
        return
    raw = span / 10.0
    step = min((m * 10 ** e for e in range(0, 6) for m in (1, 2, 5) if m * 10 ** e >= raw),
               default=raw)
    for tick in np.arange(tr.t[0] + step, tr.t[-1], step):
        i = int(np.searchsorted(tr.t, tick))
        ax.plot(tr["x_km"][i], tr["y_km"][i], "o", ms=2.5, color="black", zorder=4)
        labels.place(f"{tick:.0f} s", (tr["x_km"][i], tr["y_km"][i]), size=6, color="0.3")


def _track_labels(ax, tr: Trajectory, scenario: Scenario, labels) -> None:
    """Each radar track, labelled at its middle by the radar that holds it and its length."""
    game = scenario.game
    detections = exposure_intervals(tr.t, tr["pd_network"], game.p_low)
    for a, b in radar_tracks(detections, game.t_loss_s):
        inside = (tr.t >= a) & (tr.t <= b)
        if not inside.any() or not tr.radars:
            continue
        holder = max(tr.radars, key=lambda n: float(np.max(tr[f"pd_{n}"][inside])))
        i = np.flatnonzero(inside)[inside.sum() // 2]
        labels.place(f"{holder}: {b - a:.1f} s", (tr["x_km"][i], tr["y_km"][i]), size=7,
                     color="red" if b - a > game.t_exposure_s else "darkred")


class _Labels:
    """Text labels placed beside their points, each at the first of a few offsets whose
    box does not overlap a label already placed (so T1 and R5 do not print on each other)."""

    OFFSETS = ((6, 6), (6, -12), (-6, 6), (-6, -12), (0, 14), (0, -18), (12, 0), (-12, 0))

    def __init__(self, ax):
        self.ax, self.boxes = ax, []
        self.renderer = ax.figure.canvas.get_renderer()

    def place(self, text: str, xy, size: float = 8, **style) -> None:
        for dx, dy in self.OFFSETS:
            item = self._text(text, xy, dx, dy, size, style)
            box = item.get_window_extent(self.renderer).expanded(1.05, 1.1)
            if not any(box.overlaps(other) for other in self.boxes):
                self.boxes.append(box)
                return
            item.remove()
        dx, dy = self.OFFSETS[0]   # crowded everywhere: the first place, overlapping
        self.boxes.append(self._text(text, xy, dx, dy, size, style).get_window_extent(
            self.renderer))

    def _text(self, text, xy, dx, dy, size, style):
        return self.ax.annotate(text, xy, textcoords="offset points", xytext=(dx, dy),
                                ha="left" if dx >= 0 else "right", fontsize=size, zorder=7,
                                **style)


def _lines_of_sight(ax, tr: Trajectory, scenario: Scenario, fig, count: int = 24) -> None:
    idx = np.linspace(0, tr.t.size - 1, count).astype(int)
    segments, shades = [], []
    for spec in scenario.radars:
        pd = tr[f"pd_{spec.name}"]
        for i in idx:
            segments.append([(spec.x_km, spec.y_km), (tr["x_km"][i], tr["y_km"][i])])
            shades.append(pd[i])
    if not segments:
        return
    lines = LineCollection(segments, cmap="Greys", norm=plt.Normalize(0.0, 1.0), lw=0.8,
                           alpha=0.8, zorder=1)
    lines.set_array(np.asarray(shades))
    ax.add_collection(lines)
    fig.colorbar(lines, ax=ax, shrink=0.7, label="instantaneous Pd along the line of sight")


@_literal_text
def detection(tr: Trajectory, scenario: Scenario, out_dir: Path, fmt: str = "png",
              dpi: int = 150) -> Path:
    game = scenario.game
    t = tr.t
    fig, ax = plt.subplots(figsize=(10, 4.5))
    for name in tr.radars:
        ax.plot(t, tr[f"pd_{name}"], lw=0.8, label=f"Pd {name}")
    ax.plot(t, tr["pd_network"], color="black", lw=1.4, label="network Pd")
    ax.axhline(game.p_low, color="tab:green", ls="--", label=f"p_low = {game.p_low:g}")
    detections = exposure_intervals(t, tr["pd_network"], game.p_low)
    for k, (a, b) in enumerate(radar_tracks(detections, game.t_loss_s)):
        too_long = b - a > game.t_exposure_s
        ax.axvspan(a, b, color="red" if too_long else "orange", alpha=0.35 if too_long else 0.2)
        # Staggered: on an hour-long mission neighbouring tracks' labels would overlap.
        ax.annotate(f"{b - a:.1f} s", ((a + b) / 2, 1.02 + 0.05 * (k % 2)), ha="center",
                    fontsize=7, color="red" if too_long else "black", annotation_clip=False)
    handles, _ = ax.get_legend_handles_labels()
    handles += [Patch(color="orange", alpha=0.2,
                      label=f"radar track: detections under t_loss {game.t_loss_s:g} s apart "
                            f"(limit {game.t_exposure_s:g} s; red: too long)")]
    ax.set_ylim(0, 1.08)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("detection probability")
    ax.set_title(f"{scenario.name}: detection over time", pad=18)
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7,
              ncol=4)
    return _save(fig, out_dir, "detection", fmt, dpi)


@_literal_text
def profile(tr: Trajectory, scenario: Scenario, out_dir: Path, fmt: str = "png",
            dpi: int = 150) -> Path:
    u = scenario.uav
    panels = [("h_m", "altitude (m)", (u.altitude_min_m, u.altitude_max_m)),
              ("v_mps", "speed (m/s)", (u.speed_min_mps, u.speed_max_mps)),
              ("heading_deg", "heading (deg)", None),
              ("n_x_g", "n_x (g)", (u.n_x_min, u.n_x_max)),
              ("n_y_g", "n_y (g)", (u.n_y_min, u.n_y_max)),
              ("n_h_g", "n_h (g)", (u.n_h_min, u.n_h_max))]
    fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for ax, (col, label, bounds) in zip(axes.T.ravel(), panels, strict=True):
        ax.plot(tr.t, tr[col], lw=1.0)
        if bounds:
            for b in bounds:
                ax.axhline(b, color="grey", ls="--", lw=0.8)
        ax.set_ylabel(label)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(f"{scenario.name}: flight profile (bounds dashed)")
    return _save(fig, out_dir, "profile", fmt, dpi)


@_literal_text
def view_3d(tr: Trajectory, scenario: Scenario, out_dir: Path, fmt: str = "png",
            dpi: int = 150) -> Path:
    fig = plt.figure(figsize=(9, 7))
    ax = fig.add_subplot(projection="3d")
    for kind, sl in kind_segments(tr):
        ax.plot(tr["x_km"][sl], tr["y_km"][sl], tr["h_m"][sl],
                color="red" if kind == PhaseKind.EXPOSURE else "tab:blue",
                lw=2.5 if kind == PhaseKind.EXPOSURE else 1.0)
    for spec in scenario.radars:
        ax.scatter([spec.x_km], [spec.y_km], [spec.altitude_m], marker="D", color="black")
        ax.text(spec.x_km, spec.y_km, spec.altitude_m, f" {spec.name}")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.set_zlabel("altitude (m)")
    ax.set_title(f"{scenario.name}: 3-D view")
    return _save(fig, out_dir, "view_3d", fmt, dpi)


@_literal_text
def rcs_polar(tr: Trajectory, scenario: Scenario, world: World, out_dir: Path,
              fmt: str = "png", dpi: int = 150) -> Path:
    az = np.arange(0.0, 360.0, 0.1)
    level = world.rcs.dbsm_at(az)
    fig = plt.figure(figsize=(7, 7))
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("N")
    ax.set_theta_direction(-1)  # azimuth from the nose, positive to starboard
    ax.plot(np.radians(az), level, color="black", lw=1.0, label="RCS model (dBsm)")
    for name in tr.radars:
        seen = tr[f"azimuth_deg_{name}"]
        ax.scatter(np.radians(seen[::10]), tr[f"rcs_dbsm_{name}"][::10], s=4,
                   label=f"aspect seen by {name}")
    # Start the radial axis below the quietest level so the base curve is a visible ring.
    ax.set_rlim(float(level.min()) - 10.0, float(level.max()) + 2.0)
    ax.set_title(f"{scenario.name}: RCS pattern (dBsm) and the aspects each radar saw")
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.15), fontsize=7, ncol=2)
    return _save(fig, out_dir, "rcs_polar", fmt, dpi)


def interactive_html(tr: Trajectory, scenario: Scenario, out_dir: Path) -> Path:
    """One self-contained HTML page: the plan view with time, Pd, altitude, speed and
    phase under the pointer, radars and route points marked (plotly, radarplan[html])."""
    try:
        import plotly.graph_objects as go
    except ImportError:
        raise PlotError("--format html needs plotly: pip install 'radarplan[html]'") from None
    hover = ("t %{customdata[0]:.1f} s<br>network Pd %{customdata[1]:.3f}<br>"
             "altitude %{customdata[2]:.0f} m<br>speed %{customdata[3]:.1f} m/s<br>"
             "%{customdata[4]}<extra></extra>")
    custom = np.column_stack([tr.t, tr["pd_network"], tr["h_m"], tr["v_mps"],
                              tr["phase"].astype(str)])
    fig = go.Figure()
    fig.add_trace(go.Scatter(x=tr["x_km"], y=tr["y_km"], mode="markers+lines", name="flight",
                             marker=dict(size=3, color=tr["pd_network"], colorscale="Reds",
                                         cmin=0.0, cmax=1.0, colorbar=dict(title="network Pd")),
                             line=dict(width=1, color="lightgrey"), customdata=custom,
                             hovertemplate=hover))
    fig.add_trace(go.Scatter(x=[r.x_km for r in scenario.radars],
                             y=[r.y_km for r in scenario.radars], mode="markers+text",
                             text=[r.name for r in scenario.radars], textposition="top right",
                             marker=dict(symbol="diamond", size=10, color="black"),
                             name="radars", hoverinfo="text"))
    pts = scenario.route.points()
    fig.add_trace(go.Scatter(x=[p.x_km for p in pts], y=[p.y_km for p in pts],
                             mode="markers+text", text=[p.name for p in pts],
                             textposition="bottom right", name="route points",
                             marker=dict(size=10, color="white", line=dict(color="black",
                                                                          width=1.5))))
    fig.update_layout(title=f"{scenario.name}: plan view", xaxis_title="x (km)",
                      yaxis_title="y (km)", yaxis=dict(scaleanchor="x", scaleratio=1),
                      template="plotly_white")
    path = out_dir / "plan_view.html"
    fig.write_html(path, include_plotlyjs=True, full_html=True)
    return path


def figures_of(folder: Path, scenario: Scenario, world: World, fmt: str = "png",
               dpi: int = 150) -> list[Path]:
    """Every figure of the result folder's trajectory.csv, drawn into that folder."""
    return all_figures(read_trajectory(folder / "trajectory.csv"), scenario, world, folder,
                       fmt, dpi)


def all_figures(tr: Trajectory, scenario: Scenario, world: World, out_dir: Path,
                fmt: str = "png", dpi: int = 150) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    if fmt == "html":
        return [interactive_html(tr, scenario, out_dir)]
    return [plan_view(tr, scenario, world, out_dir, fmt, dpi),
            detection(tr, scenario, out_dir, fmt, dpi),
            profile(tr, scenario, out_dir, fmt, dpi),
            view_3d(tr, scenario, out_dir, fmt, dpi),
            rcs_polar(tr, scenario, world, out_dir, fmt, dpi)]


def mission_view(mission, out_dir: Path, fmt: str = "png", dpi: int = 150) -> Path:
    """The plan at take-off, every re-plan (flown or not) and the flown path, with the
    radars, and each threat where and when it appeared."""
    fig, ax = plt.subplots(figsize=(8, 7))
    start = mission.flown[0].plan
    ax.plot(start.track.x[0] / 1e3, start.track.x[1] / 1e3, color="grey", ls="--", lw=1.0,
            label="plan at take-off")
    colours = {"plan": "tab:green", "manoeuvre": "tab:purple", "fallback": "tab:orange"}
    for f in mission.flown[1:]:
        ax.plot(f.plan.track.x[0] / 1e3, f.plan.track.x[1] / 1e3, color=colours[f.kind],
                lw=0.8, alpha=0.7)
    for kind, label in (("plan", "re-plans flown (whole)"),
                        ("manoeuvre", "horizon manoeuvres flown (whole)"),
                        ("fallback", "fallback turns flown")):
        if any(f.kind == kind for f in mission.flown[1:]):
            ax.plot([], [], color=colours[kind], lw=0.8, label=label)
    tr = mission.track
    ax.plot(tr.x[0] / 1e3, tr.x[1] / 1e3, color="tab:blue", lw=2.0, label="flown")
    detected = tr.pd_network > mission.scenario.game.p_low
    ax.plot(np.where(detected, tr.x[0], np.nan) / 1e3, np.where(detected, tr.x[1], np.nan) / 1e3,
            color="red", lw=3.0, label="detected (network Pd > p_low)")
    for r in mission.replans:
        k = int(np.clip(np.searchsorted(tr.t, r.from_s), 0, tr.t.size - 1))
        ax.plot(tr.x[0, k] / 1e3, tr.x[1, k] / 1e3, marker="o", ms=6,
                color="tab:green" if r.adopted else "orange", zorder=6)
    for spec in mission.scenario.radars:
        ax.plot(spec.x_km, spec.y_km, marker="D", color="black", ms=7, zorder=5)
        ax.annotate(spec.name, (spec.x_km, spec.y_km), fontsize=8, xytext=(4, 4),
                    textcoords="offset points")
    for spec in mission.scenario.threats:
        ax.plot(spec.x_km, spec.y_km, marker="X", color="red", ms=9, zorder=5)
        ax.annotate(f"{spec.name} @ {spec.appears_at_s:g} s", (spec.x_km, spec.y_km),
                    fontsize=8, color="red", xytext=(4, 4), textcoords="offset points")
    for p in mission.scenario.route.points():
        ax.plot(p.x_km, p.y_km, marker="o", ms=9, mfc="white", mec="black", zorder=6)
    return _finish_map(fig, ax, f"{mission.scenario.name}: flown mission "
                       f"({mission.verdict.label})", out_dir, "mission", fmt, dpi)
