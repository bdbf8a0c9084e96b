"""How far each radar can reach: the bound by which sites that cannot see the route are
dropped, and blind radars are found."""

from __future__ import annotations

import numpy as np

from radarplan.inputs.scenario import flight_box_m
from radarplan.physics.models.earth import Earth
from radarplan.physics.models.radar import db_to_linear, snr_for_pd, snr_from_strength, swerling1_pd
from radarplan.physics.models.rcs import loudest_rcs_m2
from radarplan.physics.world import build_rcs

# A site whose Pd of the aircraft (above its own false-alarm floor) stays under this
# fraction of p_low everywhere the planner may fly is dropped, as long as all the dropped
# sites together stay under it: then no verdict can change by more than 0.1 % of p_low.
# The same fraction below which the NLP leaves a radar out of its model.
NEGLIGIBLE_PD_FRACTION = 1e-3
SITE_PRUNE_FRACTION = NEGLIGIBLE_PD_FRACTION


def reach_excess(scenario, radars) -> np.ndarray:
    """For each radar, the most it could raise its Pd above its Pfa anywhere in the
    planner's flight box and altitude range, at the aircraft's loudest aspect; 0 for a
    radar below the horizon of every point of the box (4/3 Earth).  Terrain only hides
    more, so it is left out: the figure is an upper bound."""
    x_lo, x_hi, y_lo, y_hi = flight_box_m(scenario)
    u = scenario.uav
    loud = loudest_rcs_m2(build_rcs(scenario))
    x = np.array([r.x_km * 1e3 for r in radars])
    y = np.array([r.y_km * 1e3 for r in radars])
    h = np.array([(r.altitude_m or 0.0) + r.antenna_height_m for r in radars])
    pfa = np.array([r.pfa for r in radars])
    ref_pd = np.array([r.detection.pd for r in radars])
    ref_range = np.array([r.detection.range_km * 1e3 for r in radars])
    ref_rcs = db_to_linear(np.array([r.detection.rcs_dbsm for r in radars]))
    ground = np.hypot(np.maximum.reduce([x_lo - x, np.zeros_like(x), x - x_hi]),
                      np.maximum.reduce([y_lo - y, np.zeros_like(y), y - y_hi]))
    dh = np.maximum.reduce([u.altitude_min_m - h, np.zeros_like(h), h - u.altitude_max_m])
    strength = snr_for_pd(ref_pd, pfa) * ref_range**4 / ref_rcs
    # The flat slant range is the shortest the sphere allows: an upper bound on Pd.
    excess = swerling1_pd(snr_from_strength(strength, ground**2 + dh**2, loud), pfa) - pfa
    if scenario.world.earth != "flat":
        earth = Earth.sphere(scenario.world.earth_k)
        sight = earth.horizon_m(np.maximum(h, 0.0)) + earth.horizon_m(u.altitude_max_m)
        excess = np.where(ground > sight, 0.0, excess)
    return excess


def prune_sites(scenario, first: int) -> int:
    """Drop the radars from index ``first`` on (those read from site files) that cannot
    reach the flight box, least reaching first (see SITE_PRUNE_FRACTION); returns how
    many were dropped."""
    candidates = scenario.radars[first:]
    if not candidates:
        return 0
    excess = reach_excess(scenario, candidates)
    order = np.argsort(excess, kind="stable")
    budget = SITE_PRUNE_FRACTION * scenario.game.p_low
    dropped = order[np.cumsum(excess[order]) <= budget]
    gone = set(dropped.tolist())
    scenario.radars[first:] = [r for k, r in enumerate(candidates) if k not in gone]
    return len(gone)


__all__ = ["NEGLIGIBLE_PD_FRACTION", "SITE_PRUNE_FRACTION", "prune_sites", "reach_excess"]
