"""A digital elevation model as read: altitudes on a regular grid of the scenario's local
frame, with the bilinear ground the loader checks the route against."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Grid:
    """Altitudes ``z[i, j]`` (m) at x = x0 + i dx, y = y0 + j dy (m, scenario frame)."""

    x0: float
    y0: float
    dx: float
    dy: float
    z: np.ndarray
    # What the physics derives from the grid (splines), kept with it so that every World
    # built on this scenario shares it.
    memo: dict = field(default_factory=dict, compare=False, repr=False)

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


__all__ = ["Grid"]
