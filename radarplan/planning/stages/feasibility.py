"""Necessary conditions a scenario must meet before any solve is worth trying.

Each check is a lower bound that no trajectory can beat, so a failure is a proof of
infeasibility, reported as one line naming the leg and the constraint.
"""

from __future__ import annotations

import math

from radarplan.inputs.scenario import Scenario
from radarplan.physics.models.radar import db_to_linear
from radarplan.physics.models.rcs import quietest_rcs_dbsm
from radarplan.physics.world import World


class InfeasibleScenario(Exception):
    """The scenario cannot be won, whatever the trajectory."""


def check(scenario: Scenario, world: World) -> None:
    _check_duration(scenario)
    _check_arrivals(scenario)
    _check_route_points_near_radars(scenario, world)


def _check_arrivals(scenario: Scenario) -> None:
    pts = scenario.route.points()
    v_max = scenario.uav.speed_max_mps
    distance = 0.0
    for k, length in enumerate(scenario.route.leg_lengths_m(), start=1):
        a, b = pts[k - 1], pts[k]
        distance += length
        if b.arrival_max_s is not None and distance / v_max > b.arrival_max_s:
            raise InfeasibleScenario(
                f"leg {k} ({a.name} -> {b.name}): reaching {b.name!r} by {b.arrival_max_s:g} s "
                f"needs {distance / b.arrival_max_s:.0f} m/s along the straight route, above "
                f"speed_max_mps {v_max:g}")


def _check_duration(scenario: Scenario) -> None:
    limit = scenario.route.max_duration_s
    if limit is None:
        return
    length = scenario.route.length_m() / 1e3
    fastest = length * 1e3 / scenario.uav.speed_max_mps
    if fastest > limit:
        raise InfeasibleScenario(
            f"route: the straight route is {length:.1f} km, {fastest:.0f} s even at "
            f"speed_max_mps {scenario.uav.speed_max_mps:g}, longer than max_duration_s {limit:g}")


def _check_route_points_near_radars(scenario: Scenario, world: World) -> None:
    game, uav = scenario.game, scenario.uav
    points = scenario.route.points()
    quietest = float(db_to_linear(quietest_rcs_dbsm(world.rcs)))
    for k, point in enumerate(points):
        for r, (spec, radar) in enumerate(zip(scenario.radars, world.radars, strict=True)):
            # Within this distance the radar alone sees even the quietest aspect, at any
            # altitude the point allows.
            heights = (point.altitude_m,) * 2 if point.altitude_m is not None else \
                (uav.altitude_min_m, uav.altitude_max_m)
            horizontal = world.surely_covered_m(r, game.p_low, quietest, heights)
            d = math.hypot(point.x_km * 1e3 - radar.x_m, point.y_km * 1e3 - radar.y_m)
            if d >= horizontal:
                continue
            # In and out (one way at the start or the end) at full speed, straight.
            ways = 1 if k in (0, len(points) - 1) else 2
            t_min = ways * (horizontal - d) / uav.speed_max_mps
            if t_min > game.t_exposure_s:
                leg = max(k, 1)
                a, b = points[leg - 1].name, points[leg].name
                raise InfeasibleScenario(
                    f"leg {leg} ({a} -> {b}): route point {point.name!r} lies {d / 1e3:.1f} km "
                    f"from radar {spec.name!r}, inside the {horizontal / 1e3:.1f} km within "
                    f"which it detects even the quietest aspect with Pd > p_low; being there "
                    f"costs at least {t_min:.0f} s of exposure, more than t_exposure "
                    f"{game.t_exposure_s:g} s")
