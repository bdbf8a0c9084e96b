"""A digital elevation model on a regular grid of the scenario's local frame.

Two views of it: the exact one the verifier uses (bilinear ground, lines of sight marched
over the grid at its resolution) and a smooth one for the NLP (cubic B-splines of the
ground, raised to the highest of each point's neighbours first, and of each radar's lowest
visible altitude, lowered to the lowest of them: between grid points the NLP keeps more
clearance and fears more radars than the exact check does).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from radarplan.models.earth import Earth

_CHUNK_SAMPLES = 4_000_000   # points x ray samples marched at once (memory ~100 MB)


@dataclass(frozen=True)
class Dem:
    """Altitudes ``z[i, j]`` (m) at x = x0 + i dx, y = y0 + j dy (m, scenario frame)."""

    x0: float
    y0: float
    dx: float
    dy: float
    z: np.ndarray
    _splines: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def xs(self) -> np.ndarray:
        return self.x0 + self.dx * np.arange(self.z.shape[0])

    @property
    def ys(self) -> np.ndarray:
        return self.y0 + self.dy * np.arange(self.z.shape[1])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        return (self.x0, self.x0 + self.dx * (self.z.shape[0] - 1),
                self.y0, self.y0 + self.dy * (self.z.shape[1] - 1))

    @property
    def step_m(self) -> float:
        return min(self.dx, self.dy)

    def clip_inside(self, x_lo: float, x_hi: float, y_lo: float, y_hi: float):
        """The box cut to one grid step inside the DEM, where the aircraft may fly: off
        the grid nothing is known of the ground."""
        e, step = self.extent, self.step_m
        return (max(x_lo, e[0] + step), min(x_hi, e[1] - step),
                max(y_lo, e[2] + step), min(y_hi, e[3] - step))

    def contains(self, x, y, margin_m: float = 0.0) -> np.ndarray:
        x_lo, x_hi, y_lo, y_hi = self.extent
        x, y = np.asarray(x), np.asarray(y)
        return ((x >= x_lo + margin_m) & (x <= x_hi - margin_m) &
                (y >= y_lo + margin_m) & (y <= y_hi - margin_m))

    def ground(self, x, y, outside: float = 0.0) -> np.ndarray:
        """Bilinear altitude of the ground at (x, y); ``outside`` beyond the grid."""
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        nx, ny = self.z.shape
        fx = (x - self.x0) / self.dx
        fy = (y - self.y0) / self.dy
        inside = (fx >= 0) & (fx <= nx - 1) & (fy >= 0) & (fy <= ny - 1)
        i = np.clip(np.floor(fx).astype(int), 0, nx - 2)
        j = np.clip(np.floor(fy).astype(int), 0, ny - 2)
        tx, ty = np.clip(fx - i, 0.0, 1.0), np.clip(fy - j, 0.0, 1.0)
        z = self.z
        val = ((1 - tx) * (1 - ty) * z[i, j] + tx * (1 - ty) * z[i + 1, j] +
               (1 - tx) * ty * z[i, j + 1] + tx * ty * z[i + 1, j + 1])
        return np.where(inside, val, outside)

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
        if name not in self._splines:
            from scipy.ndimage import maximum_filter, minimum_filter  # 0.35 s: terrain only
            pick = maximum_filter if err == "high" else minimum_filter
            safe = pick(values(), size=3, mode="nearest")
            self._splines[name] = ca.interpolant(name, "bspline", [xs, ys],
                                                 safe.ravel(order="F"))
        return self._splines[name]


__all__ = ["Dem"]
