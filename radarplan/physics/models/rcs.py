"""Azimuth-dependent radar cross section models.

All models map the (cos, sin) of the aspect azimuth to RCS in dBsm, smoothly and
periodically, so the NLP sees no wrap-around and no kink.

- ``PeaksRcs``: a base curve plus narrow peaks (the paper's model).  Peaks add in
  square metres on top of the base, so the RCS at a peak centre is the stated maximum.
  Peak shapes are periodic by construction: the Gaussian is the von Mises form
  ``exp(kappa (cos d - 1))`` (a Gaussian of std ``1/sqrt(kappa)`` for small d), the
  Lorentzian is the wrapped Cauchy kernel.
- ``TableRcs``: measured data, azimuth_deg -> rcs_dbsm, interpolated by a periodic
  cubic spline in dB.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from radarplan.physics.models.numeric import evaluate

WIDTH_LEVELS = {"fwhm": 0.5, "full_width_10db": 0.1}


@dataclass(frozen=True)
class Peak:
    azimuth_deg: float
    rcs_dbsm: float
    width_deg: float


class RcsModel:
    """Base class: subclasses give ``dbsm(cos_az, sin_az)`` for CasADi symbols."""

    def dbsm(self, cos_az, sin_az):  # pragma: no cover - abstract
        raise NotImplementedError

    def function(self) -> ca.Function:
        """(cos az, sin az) -> dBsm, built once per model (sampling asks for it often)."""
        return _rcs_function(self)

    def dbsm_at(self, azimuth_deg) -> np.ndarray:
        """RCS in dBsm at azimuths in degrees (numpy in, numpy out)."""
        az = np.radians(np.atleast_1d(np.asarray(azimuth_deg, dtype=float)))
        return evaluate(self.function(), np.cos(az)[None, :], np.sin(az)[None, :])[0]


def _harmonics(cos_az, sin_az, order: int):
    """cos(k az), sin(k az) for k = 1..order by repeated complex multiplication."""
    out = []
    ck, sk = cos_az, sin_az
    for _ in range(order):
        out.append((ck, sk))
        ck, sk = ck * cos_az - sk * sin_az, sk * cos_az + ck * sin_az
    return out


@dataclass(frozen=True)
class PeaksRcs(RcsModel):
    """Base level (with optional Fourier harmonics in dB) plus narrow periodic peaks."""

    base_dbsm: float
    peaks: Sequence[Peak] = ()
    shape: str = "gaussian"
    width_meaning: str = "fwhm"
    base_cos_db: Sequence[float] = field(default_factory=tuple)
    base_sin_db: Sequence[float] = field(default_factory=tuple)

    def __post_init__(self):
        if self.shape not in ("gaussian", "lorentzian"):
            raise ValueError(f"unknown peak shape {self.shape!r}")
        if self.width_meaning not in (*WIDTH_LEVELS, "sigma"):
            raise ValueError(f"unknown width meaning {self.width_meaning!r}")
        if self.width_meaning == "sigma" and self.shape != "gaussian":
            raise ValueError("width_meaning 'sigma' applies to the gaussian shape only")

    def base_db(self, cos_az, sin_az):
        order = max(len(self.base_cos_db), len(self.base_sin_db))
        value = self.base_dbsm
        for k, (ck, sk) in enumerate(_harmonics(cos_az, sin_az, order)):
            if k < len(self.base_cos_db):
                value = value + self.base_cos_db[k] * ck
            if k < len(self.base_sin_db):
                value = value + self.base_sin_db[k] * sk
        return value

    def without_peaks(self) -> PeaksRcs:
        return PeaksRcs(self.base_dbsm, (), base_cos_db=self.base_cos_db,
                        base_sin_db=self.base_sin_db)

    def peak_excess_db(self, azimuth_deg: np.ndarray) -> np.ndarray:
        """What the peaks add to the base curve, in dB, at each azimuth."""
        return self.dbsm_at(azimuth_deg) - self.without_peaks().dbsm_at(azimuth_deg)

    def skirt_floor_db(self, step_deg: float = 0.05) -> float:
        """The least the peaks add to the base at any azimuth: about 0 dB for narrow
        Gaussian peaks, some dB for heavy-tailed (Lorentzian) ones."""
        return float(np.min(self.peak_excess_db(np.arange(0.0, 360.0, step_deg))))

    def shape_parameter(self, width_deg: float) -> float:
        """kappa (gaussian) or rho (lorentzian) for a peak of the given width."""
        half = math.radians(width_deg) / 2.0
        if self.width_meaning == "sigma":
            return 1.0 / math.radians(width_deg) ** 2
        level = WIDTH_LEVELS[self.width_meaning]
        if self.shape == "gaussian":
            return math.log(1.0 / level) / (1.0 - math.cos(half))
        # Wrapped Cauchy (1-r)^2 / (1 + r^2 - 2 r cos d) = level at d = half: a quadratic
        # in r with unit product of roots; the root inside (0, 1) is the kernel.
        b = (2.0 * level * math.cos(half) - 2.0) / (1.0 - level)
        return (-b - math.sqrt(b * b - 4.0)) / 2.0

    def peak_shape(self, cos_d, width_deg: float):
        p = self.shape_parameter(width_deg)
        if self.shape == "gaussian":
            return np.exp(p * (cos_d - 1.0)) if _numeric(cos_d) else ca.exp(p * (cos_d - 1.0))
        return (1.0 - p) ** 2 / (1.0 + p * p - 2.0 * p * cos_d)

    def dbsm(self, cos_az, sin_az):
        base_m2 = 10.0 ** (self.base_db(cos_az, sin_az) / 10.0)
        total = base_m2
        for peak in self.peaks:
            a = math.radians(peak.azimuth_deg)
            ca_, sa = math.cos(a), math.sin(a)
            excess = 10.0 ** (peak.rcs_dbsm / 10.0) - 10.0 ** (self.base_db(ca_, sa) / 10.0)
            cos_d = cos_az * ca_ + sin_az * sa
            total = total + excess * self.peak_shape(cos_d, peak.width_deg)
        return 10.0 * ca.log10(total) if not _numeric(total) else 10.0 * np.log10(total)


@lru_cache(maxsize=64)
def _rcs_function(model: RcsModel) -> ca.Function:
    c, s = ca.SX.sym("cos_az"), ca.SX.sym("sin_az")
    return ca.Function("rcs_dbsm", [c, s], [model.dbsm(c, s)], ["cos_az", "sin_az"],
                       ["rcs_dbsm"])


# A table's peaks are its features narrower than this: what a turn can sweep between two
# collocation nodes (a 4 g turn at 230 m/s turns about 10 deg/s).
TABLE_PEAK_WIDTH_DEG = 30.0


def quiet_rcs(rcs: RcsModel) -> RcsModel:
    """The model without its peaks: a peaks model raised by what their skirts add
    everywhere; a table with its narrow features shaved off (``TableRcs.without_peaks``)."""
    if isinstance(rcs, PeaksRcs):
        return replace(rcs.without_peaks(), base_dbsm=rcs.base_dbsm + rcs.skirt_floor_db())
    return rcs.without_peaks()


def loudest_rcs_m2(rcs: RcsModel, step_deg: float = 0.05) -> float:
    return float(10.0 ** (np.max(rcs.dbsm_at(np.arange(0.0, 360.0, step_deg))) / 10.0))


def quietest_rcs_dbsm(rcs: RcsModel, step_deg: float = 0.1) -> float:
    return float(np.min(rcs.dbsm_at(np.arange(0.0, 360.0, step_deg))))


class TableRcs(RcsModel):
    """Periodic cubic-spline interpolation of a measured table in dB.

    The table runs from 0 to 360 deg with equal end values.  CasADi's interpolating
    B-spline is built over four copies of the period, so inside the copies that atan2
    reaches it is a periodic spline to within the spline's geometric decay of end effects.
    """

    def __init__(self, azimuth_deg: Sequence[float], rcs_dbsm: Sequence[float]):
        az = np.asarray(azimuth_deg, dtype=float)
        val = np.asarray(rcs_dbsm, dtype=float)
        self.azimuth_deg, self.rcs_dbsm = az, val
        period_az, period_val = az[:-1], val[:-1]
        # Four copies reach well past (-180, 180], the range atan2 returns.
        grid = np.concatenate([period_az + 360.0 * k for k in (-2, -1, 0, 1)])
        data = np.tile(period_val, 4)
        self._spline = ca.interpolant("rcs_table", "bspline", [grid.tolist()], data.tolist())

    def dbsm(self, cos_az, sin_az):
        az_deg = ca.atan2(sin_az, cos_az) * (180.0 / math.pi)
        return self._spline(az_deg)

    def without_peaks(self, width_deg: float = TABLE_PEAK_WIDTH_DEG,
                      step_deg: float = 0.5) -> TableRcs:
        """The table's morphological opening over ``width_deg`` (a running minimum, then
        a running maximum, round the circle): every feature narrower than that shaved
        off, broad lobes kept as they are.  Never below the quietest measured value: the
        spline through a spike rings below the samples either side of it, the opening
        kept those two dips and joined them across the spike, and a spike on the floor
        of a 5 deg table (a generated spiky table's) became a band 1.8 dB quieter than any measured
        value, where the table is loudest.  (Opened on the samples joined by straight
        lines instead, a spike on a loud beam lost its 0.25 dB band too, and a generated loud-beam table's
        plan came out 26.5 km longer, its objective 2.41 against 2.21; a generated loud-beam table lost.)"""
        from scipy.ndimage import maximum_filter1d, minimum_filter1d
        az = np.arange(0.0, 360.0, step_deg)
        size = max(int(round(width_deg / step_deg)), 1)
        opened = maximum_filter1d(minimum_filter1d(self.dbsm_at(az), size, mode="wrap"),
                                  size, mode="wrap")
        opened = np.maximum(opened, float(np.min(self.rcs_dbsm)))
        return TableRcs(np.append(az, 360.0), np.append(opened, opened[0]))


def _numeric(value) -> bool:
    return not isinstance(value, (ca.SX, ca.MX, ca.DM))
