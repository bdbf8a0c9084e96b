"""The Earth between a radar and the aircraft: slant range, horizon and line of sight.

The Earth is a sphere of effective radius ``k R_e`` (k = 4/3 stands for standard
atmospheric refraction), or flat (infinite radius).  Horizontal positions are a local
frame whose distances are ground distances.  The line of sight uses the parabolic
approximation of the curved ground, in which the classic horizon formula
``d <= sqrt(2 k R_e h_1) + sqrt(2 k R_e h_2)`` is exact, so the NLP's smooth mask, the
verifier's exact one and a terrain ray march all agree on flat ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

EARTH_RADIUS_M = 6_371_008.8   # IUGG mean radius
STANDARD_K = 4.0 / 3.0
# The NLP's visibility factor is a logistic of the clearance over the lowest visible
# altitude: this wide (m), shifted VISIBILITY_SHIFT widths below it, so the factor is
# above 0.993 wherever the exact mask says visible (the NLP errs towards seeing).
VISIBILITY_WIDTH_M = 30.0
VISIBILITY_SHIFT = 5.0


def _is_symbolic(v) -> bool:
    return isinstance(v, (ca.SX, ca.MX))


@dataclass(frozen=True)
class Earth:
    """A flat Earth (``radius_m`` = inf) or a sphere of effective radius ``radius_m``."""

    radius_m: float = math.inf

    @classmethod
    def sphere(cls, k: float = STANDARD_K) -> Earth:
        return cls(k * EARTH_RADIUS_M)

    @property
    def flat(self) -> bool:
        return math.isinf(self.radius_m)

    def slant_range_sq(self, ground_sq, h1, h2):
        """Squared straight-line distance between heights h1 and h2 a ground distance
        sqrt(ground_sq) apart.  On the sphere this is the law of cosines written as
        (h2-h1)^2 + 4 r1 r2 sin^2(theta/2), its sine expanded to the theta^6 term so
        that it stays smooth in ground_sq (relative error < 1e-9 up to 1000 km)."""
        dh2 = (h2 - h1) ** 2
        if self.flat:
            return ground_sq + dh2
        r = self.radius_m
        stretch = (r + h1) * (r + h2) / (r * r)
        t2 = ground_sq / (r * r)
        return dh2 + stretch * ground_sq * (1.0 - t2 / 12.0 + t2 * t2 / 360.0)

    def horizon_m(self, height_m):
        """Ground distance to the horizon seen from ``height_m`` above a sphere's surface."""
        return np.sqrt(2.0 * self.radius_m * np.maximum(height_m, 0.0))

    def visible_floor_m(self, ground_sq, radar_height_m):
        """Lowest height above the (smooth) surface visible from a radar ``radar_height_m``
        above it, a ground distance sqrt(ground_sq) away: the inverse of the horizon
        formula.  CasADi or numpy."""
        if self.flat:
            return 0.0 * ground_sq
        if _is_symbolic(ground_sq):
            reach = ca.sqrt(2.0 * self.radius_m * ca.fmax(radar_height_m, 0.0))
            beyond = ca.fmax(ca.sqrt(ground_sq + 1.0) - reach, 0.0)
        else:
            reach = float(self.horizon_m(max(radar_height_m, 0.0)))
            beyond = np.maximum(np.sqrt(ground_sq) - reach, 0.0)
        return beyond ** 2 / (2.0 * self.radius_m)

    def los_floor_m(self, ground_m, radar_h, samples_s, samples_z):
        """Lowest altitude visible at ground distance ``ground_m`` from a radar at
        altitude ``radar_h``, over terrain of altitudes ``samples_z`` at ground distances
        ``samples_s`` along the ray (numpy; the last axis runs along the ray).

        The straight line from the radar to a target at altitude h passes at distance s
        at altitude radar_h + (h - radar_h) s/d - s (d - s) / (2 R) above the sphere; it
        clears the terrain there when h >= radar_h + d (z - radar_h) / s + d (d - s) / (2 R).
        """
        d = np.asarray(ground_m, dtype=float)[..., None]
        s = np.asarray(samples_s, dtype=float)
        bulge = 0.0 if self.flat else d * (d - s) / (2.0 * self.radius_m)
        with np.errstate(divide="ignore", invalid="ignore"):
            need = radar_h + d * (np.asarray(samples_z) - radar_h) / s + bulge
        need = np.where((s > 0.0) & (s < d), need, -np.inf)
        return need.max(axis=-1)


def visibility_factor(clearance_m):
    """Smooth stand-in for the mask 'clearance >= 0' (CasADi or numpy): see
    VISIBILITY_WIDTH_M.  Written as a tanh, which neither overflows nor divides by zero."""
    z = (clearance_m + VISIBILITY_SHIFT * VISIBILITY_WIDTH_M) / (2.0 * VISIBILITY_WIDTH_M)
    tanh = ca.tanh if _is_symbolic(z) else np.tanh
    return 0.5 * (1.0 + tanh(z))
