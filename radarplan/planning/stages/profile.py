"""A guess trajectory sampled densely, as the scheduler sees it, and the RCS's quiet arcs."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from radarplan.physics.models.rcs import PeaksRcs, RcsModel, loudest_rcs_m2, quiet_rcs
from radarplan.physics.world import World


@dataclass
class Profile:
    t: np.ndarray
    pd: np.ndarray            # network Pd with the full RCS model
    arc: np.ndarray           # (radars, samples) quiet-arc index, -1 inside a peak
    peak_pd: np.ndarray       # (radars, samples) Pd if the radar saw the loudest aspect
    leg_ends: list[float]
    aspect: np.ndarray | None = None   # (radars, samples) radians
    quiet_pd: np.ndarray | None = None  # network Pd with the peak-free RCS
    # (radars, samples) rad/s: how fast each aspect moves with the nose held (the line of
    # sight turning as the aircraft flies on); a turn adds its rate to every aspect.
    sight_rate: np.ndarray | None = None


def quiet_arcs(rcs: RcsModel, step_deg: float = 0.05) -> list[tuple[float, float]]:
    """Azimuth arcs (centre, half width, radians) clear of every RCS peak.

    For a peaks model a point is quiet where the peaks add less than 1 dB more than they
    add at the quietest azimuth (0 dB for narrow Gaussian peaks; Lorentzian skirts never
    fall that low).  For a table, the peaks are what rises more than 3 dB above the
    table's morphological opening over TABLE_PEAK_WIDTH_DEG (the curve with every feature
    narrower than that shaved off): narrow spikes, which a turn can sweep between two
    nodes, get sectors; broad lobes (a loud beam) are left to the Pd constraint at the
    nodes, which samples them well.
    """
    az = np.arange(0.0, 360.0, step_deg)
    if isinstance(rcs, PeaksRcs):
        excess = rcs.peak_excess_db(az)
        quiet = excess < excess.min() + 1.0
    else:
        level = rcs.dbsm_at(az)
        quiet = level - quiet_rcs(rcs).dbsm_at(az) < 3.0
    if quiet.all():
        return [(0.0, math.pi)]
    first_loud = int(np.flatnonzero(~quiet)[0])
    q = np.roll(quiet, -first_loud)  # starts on a loud sample, so no arc wraps
    arcs = []
    edges = np.flatnonzero(np.diff(np.concatenate([[0], q.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        lo = az[(a + first_loud) % az.size]
        width = (b - a - 1) * step_deg
        arcs.append((math.radians(lo + width / 2), math.radians(width / 2)))
    return arcs


def beyond_arc(aspect_rad: np.ndarray, centre_rad: float, half_rad: float) -> np.ndarray:
    """How far each aspect lies outside the arc ``centre_rad`` +- ``half_rad`` (rad;
    negative inside)."""
    return np.arccos(np.clip(np.cos(aspect_rad - centre_rad), -1.0, 1.0)) - half_rad


def arc_index(aspect_rad: np.ndarray, arcs: list[tuple[float, float]]) -> np.ndarray:
    idx = np.full(aspect_rad.shape, -1)
    for k, (c, h) in enumerate(arcs):
        idx[np.cos(aspect_rad - c) >= math.cos(h)] = k
    return idx


def first_arc(seq: np.ndarray) -> int:
    """The first quiet arc in a radar's sequence of arc indices (-1: none)."""
    known = seq[seq >= 0]
    return int(known[0]) if known.size else -1


def profile_of(world: World, t: np.ndarray, x: np.ndarray, leg_ends: list[float],
               arcs) -> Profile:
    """Network Pd, quiet-arc index and worst-aspect Pd of each radar along states ``x``."""
    seen = world.detect(x)
    aspect = np.arctan2(seen.sin_az, seen.cos_az)
    sight_rate = None
    if t.size > 1:
        # aspect = heading - line of sight, so the line of sight's share of the aspect
        # rate is the aspect rate less the turn rate.
        sight_rate = (np.gradient(np.unwrap(aspect, axis=1), t, axis=1)
                      - np.gradient(np.unwrap(x[4]), t)[None, :])
    return Profile(t=t, pd=seen.pd_network, arc=arc_index(aspect, arcs),
                   peak_pd=world.pd_at_rcs(x, loudest_rcs_m2(world.rcs)),
                   leg_ends=list(leg_ends), aspect=aspect,
                   quiet_pd=world.detect(x, world.quiet_rcs()).pd_network,
                   sight_rate=sight_rate)
