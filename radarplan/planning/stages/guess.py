"""Initial guesses for the planner's phases."""

from __future__ import annotations

import numpy as np

from radarplan.inputs.scenario import Scenario
from radarplan.planning import ocp
from radarplan.planning.stages.formulation import plan_controls
from radarplan.planning.stages.types import Schedule


def straight_line(scenario: Scenario, schedule: Schedule) -> dict[str, ocp.Guess]:
    """Each leg flown straight at the middle speed (or the given start speed), level."""
    u = scenario.uav
    speed = scenario.route.start.speed_mps or 0.5 * (u.speed_min_mps + u.speed_max_mps)
    pts = np.array(scenario.route.points_m())
    points = scenario.route.points()
    headings = np.unwrap(scenario.route.leg_headings_rad())
    altitudes = [p.altitude_m for p in points]
    h = scenario.route.start.altitude_m
    leg_h = []
    for alt in altitudes[1:]:
        nxt = alt if alt is not None else h
        leg_h.append((h, nxt))
        h = nxt
    t_leg_start, samples = 0.0, {}
    for leg in range(len(pts) - 1):
        a, b = pts[leg], pts[leg + 1]
        duration = scenario.route.leg_lengths_m()[leg] / speed
        t = np.linspace(t_leg_start, t_leg_start + duration, 50)
        s = (t - t_leg_start) / duration
        samples[leg] = (t, np.vstack([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]),
                                      leg_h[leg][0] + s * (leg_h[leg][1] - leg_h[leg][0]),
                                      np.full_like(t, speed), np.full_like(t, headings[leg]),
                                      np.zeros_like(t)]))
        t_leg_start += duration
    t_all = np.concatenate([samples[k][0] for k in sorted(samples)])
    x_all = np.hstack([samples[k][1] for k in sorted(samples)])
    u_all = plan_controls(np.vstack([np.zeros_like(t_all), np.zeros_like(t_all),
                                     np.ones_like(t_all)]))
    ends = [samples[k][0][-1] for k in sorted(samples)]
    return split(schedule, t_all, x_all, u_all, leg_ends=ends)


def split(schedule: Schedule, t: np.ndarray, x: np.ndarray, u: np.ndarray,
          leg_ends: list[float], boundaries: list[float] | None = None) -> dict[str, ocp.Guess]:
    """Cut one sampled trajectory into the schedule's phases.

    ``boundaries`` are the phase end times (the last of each leg must be its leg end);
    without them each leg's time is shared out by the phases' duration guesses.
    """
    order = np.argsort(t, kind="stable")
    t, x, u = t[order], x[:, order], u[:, order]
    keep = np.concatenate([[True], np.diff(t) > 1e-9])
    t, x, u = t[keep], x[:, keep], u[:, keep]
    if boundaries is None:
        boundaries = _share_out(schedule, leg_ends)
    guesses, start = {}, float(t[0])
    for name, end in zip(schedule.names(), boundaries, strict=True):
        inside = (t > start) & (t < end)
        times = np.concatenate([[start], t[inside], [end]])
        guesses[name] = ocp.Guess(
            t=times, x=np.vstack([np.interp(times, t, row) for row in x]),
            u=np.vstack([np.interp(times, t, row) for row in u]))
        start = end
    return guesses


def _share_out(schedule: Schedule, leg_ends: list[float]) -> list[float]:
    bounds, leg_start = [], 0.0
    for leg, leg_end in enumerate(leg_ends):
        plans = [p for p in schedule.phases if p.leg == leg]
        total = sum(p.duration_guess_s for p in plans)
        acc = leg_start
        for p in plans:
            acc += p.duration_guess_s * (leg_end - leg_start) / total
            bounds.append(acc)
        bounds[-1] = leg_end
        leg_start = leg_end
    return bounds
