"""The scenario's local frame on the WGS84 ellipsoid.

x (east) and y (north) are an azimuthal equidistant projection centred on the scenario's
origin: distances and bearings from the origin are geodesic, and ground distances
elsewhere err by about (d/R)^2 / 3 relative (under 0.1 % within 500 km), well inside the
radar model's own uncertainty.  PROJ does the projection, in both directions.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pyproj import CRS, Geod, Transformer

WGS84 = "EPSG:4326"


@dataclass(frozen=True)
class LocalFrame:
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    _tf: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def crs(self) -> CRS:
        return CRS.from_proj4(f"+proj=aeqd +lat_0={self.lat_deg!r} +lon_0={self.lon_deg!r} "
                              "+x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs")

    def _transformer(self, inverse: bool) -> Transformer:
        if inverse not in self._tf:
            a, b = (self.crs, WGS84) if inverse else (WGS84, self.crs)
            self._tf[inverse] = Transformer.from_crs(a, b, always_xy=True)
        return self._tf[inverse]

    def to_local(self, lat_deg, lon_deg) -> tuple[np.ndarray, np.ndarray]:
        """(lat, lon) in degrees -> (x, y) in metres."""
        return self._transformer(False).transform(np.asarray(lon_deg, dtype=float),
                                                  np.asarray(lat_deg, dtype=float))

    def to_geodetic(self, x_m, y_m) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) in metres -> (lat, lon) in degrees."""
        lon, lat = self._transformer(True).transform(np.asarray(x_m, dtype=float),
                                                     np.asarray(y_m, dtype=float))
        return lat, lon


def geodesic_m(lat1, lon1, lat2, lon2) -> float:
    """Distance on the WGS84 ellipsoid between two points (degrees)."""
    return float(Geod(ellps="WGS84").inv(lon1, lat1, lon2, lat2)[2])


__all__ = ["LocalFrame", "geodesic_m", "WGS84"]
