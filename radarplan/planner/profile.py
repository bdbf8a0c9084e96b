"""Dense detection profile of a trajectory, as the scheduler needs it."""

from __future__ import annotations

import numpy as np

from radarplan.models.geometry import slant_range_sq
from radarplan.models.numeric import evaluate
from radarplan.planner.corridor import quiet_rcs
from radarplan.planner.schedule import Profile, arc_index
from radarplan.world import World


def loudest_rcs_m2(world: World) -> float:
    return float(10.0 ** (np.max(world.rcs.dbsm_at(np.arange(0.0, 360.0, 0.05))) / 10.0))


def profile_of(world: World, t: np.ndarray, x: np.ndarray, leg_ends: list[float],
               arcs) -> Profile:
    """Network Pd, quiet-arc index and worst-aspect Pd of each radar along states ``x``."""
    pd_net, _, _, cos_az, sin_az = evaluate(world.detection_function(), x)
    n_r = len(world.radars)
    cos_az, sin_az = np.reshape(cos_az, (n_r, t.size)), np.reshape(sin_az, (n_r, t.size))
    aspect = np.arctan2(sin_az, cos_az)
    loud = loudest_rcs_m2(world)
    peak = np.vstack([r.pd(slant_range_sq(x[0], x[1], x[2], r.x_m, r.y_m, r.h_m), loud)
                      for r in world.radars]) if n_r else np.zeros((0, t.size))
    quiet = np.atleast_1d(evaluate(world.detection_function(quiet_rcs(world)), x)[0])
    return Profile(t=t, pd=np.atleast_1d(pd_net), arc=arc_index(aspect, arcs), peak_pd=peak,
                   leg_ends=list(leg_ends), aspect=aspect, quiet_pd=quiet)
