"""A digital elevation model on a regular grid of the scenario's local frame.

Two views of it: the exact one the verifier uses (bilinear ground, lines of sight marched
over the grid at its resolution) and a smooth one for the NLP (cubic B-splines of the
ground, raised to the highest of each point's neighbours first, and of each radar's lowest
visible altitude, lowered to the lowest of them: between grid points the NLP keeps more
clearance and fears more radars than the exact check does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from radarplan.inputs.grid import Grid
from radarplan.physics.models.earth import Earth

_CHUNK_SAMPLES = 4_000_000   # points x ray samples marched at once (memory ~100 MB)


@dataclass(frozen=True)
class Dem(Grid):
    """The grid with what the physics asks of it: lines of sight and smooth splines."""

    @classmethod
    def on(cls, grid: Grid) -> Dem:
        return cls(grid.x0, grid.y0, grid.dx, grid.dy, grid.z, grid.memo)

    def los_floor(self, earth: Earth, radar_xyh: tuple[float, float, float],
                  px, py) -> np.ndarray:
        """Lowest altitude at which points (px, py) are in the radar's line of sight:
        the ray is marched over the ground every grid step, the Earth's curvature
        included (Earth.los_floor_m).  Beyond the grid the ground is at sea level."""
        rx, ry, rh = radar_xyh
        px, py = np.ravel(px).astype(float), np.ravel(py).astype(float)
        d = np.hypot(px - rx, py - ry)
        out = np.full(d.size, -np.inf)
        step = self.step_m
        order = np.argsort(d)
        count = max(1, _CHUNK_SAMPLES // max(int(math.ceil(d.max(initial=0.0) / step)), 1))
        for start in range(0, order.size, count):
            idx = order[start:start + count]
            s = step * np.arange(1, max(int(math.ceil(d[idx].max() / step)), 1) + 1)
            frac = s[None, :] / np.maximum(d[idx, None], 1e-9)
            zx = rx + (px[idx, None] - rx) * frac
            zy = ry + (py[idx, None] - ry) * frac
            out[idx] = earth.los_floor_m(d[idx], rh, s, self.ground(zx, zy))
        return out

    def spline(self, name: str, values, xs: np.ndarray, ys: np.ndarray,
               err: str = "high") -> ca.Function:
        """A cubic B-spline on the grid (xs, ys) of ``values()`` (called only the first
        time ``name`` is asked for), first raised to each point's highest neighbour
        (``err="high"``: the ground) or lowered to its lowest (``"low"``: the lowest
        visible altitude), so that between grid points it errs on the safe side."""
        if name not in self.memo:
            from scipy.ndimage import maximum_filter, minimum_filter  # 0.35 s: terrain only
            pick = maximum_filter if err == "high" else minimum_filter
            safe = pick(values(), size=3, mode="nearest")
            self.memo[name] = ca.interpolant(name, "bspline", [xs, ys],
                                                 safe.ravel(order="F"))
        return self.memo[name]


__all__ = ["Dem"]
