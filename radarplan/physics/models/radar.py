"""Swerling I detection, the radar equation and network detection probability.

Swerling I single-look detection: ``Pd = Pfa ** (1 / (1 + SNR))``.  A radar is fully
described by one reference point (a target of RCS sigma0 seen at range R0 with
probability Pd_ref) and its Pfa; then ``SNR0 = ln(Pfa)/ln(Pd_ref) - 1`` and the radar
equation gives ``SNR = SNR0 (R0/R)^4 sigma/sigma0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

# Keeps 1/R^4 finite at the radar site itself; 1 m^2 is far below any real slant range.
_RANGE_FLOOR_M2 = 1.0


def snr_for_pd(pd, pfa):
    """Single-look SNR (linear) at which a Swerling I target is detected with ``pd``."""
    return np.log(pfa) / np.log(pd) - 1.0


def swerling1_pd(snr, pfa):
    """Swerling I detection probability for linear SNR (CasADi or numpy)."""
    return np.exp(np.log(pfa) / (1.0 + snr)) if _is_numeric(snr) else ca.exp(
        np.log(pfa) / (1.0 + snr))


def network_pd(pd_each):
    """Probability that at least one of independent radars detects: ``1 - prod(1 - Pd_i)``.

    ``pd_each`` is a CasADi column or a numpy array whose first axis runs over radars.
    """
    if _is_numeric(pd_each):
        return 1.0 - np.prod(1.0 - np.asarray(pd_each), axis=0)
    miss = 1.0
    for i in range(pd_each.shape[0]):
        miss = miss * (1.0 - pd_each[i])
    return 1.0 - miss


def db_to_linear(db):
    return 10.0 ** (np.asarray(db) / 10.0) if _is_numeric(db) else 10.0 ** (db / 10.0)


@dataclass(frozen=True)
class Radar:
    """One ground radar, defined by a detection reference point and Pfa (SI units)."""

    name: str
    x_m: float
    y_m: float
    h_m: float
    ref_range_m: float
    ref_rcs_m2: float
    ref_pd: float
    pfa: float = 1e-6

    @property
    def snr0(self) -> float:
        return float(snr_for_pd(self.ref_pd, self.pfa))

    @property
    def strength(self) -> float:
        """SNR0 R0^4 / sigma0: the radar equation's constant, SNR = strength sigma / R^4."""
        return self.snr0 * self.ref_range_m**4 / self.ref_rcs_m2

    def snr(self, slant_range_sq_m2, rcs_m2):
        """Radar equation (2) from the squared slant range, so no sqrt enters the NLP."""
        r_sq = slant_range_sq_m2 + _RANGE_FLOOR_M2
        return self.snr0 * (self.ref_range_m**2 / r_sq) ** 2 * (rcs_m2 / self.ref_rcs_m2)

    def pd(self, slant_range_sq_m2, rcs_m2):
        return swerling1_pd(self.snr(slant_range_sq_m2, rcs_m2), self.pfa)

    def range_for_pd(self, pd: float, rcs_m2: float) -> float:
        """Slant range at which a target of ``rcs_m2`` is detected with probability ``pd``."""
        if pd >= 1.0:
            return 0.0  # certainty needs infinite SNR
        needed = snr_for_pd(pd, self.pfa)
        if needed <= 0.0:
            return float("inf")  # Pd falls to Pfa only at infinite range
        ratio = self.snr0 / needed * rcs_m2 / self.ref_rcs_m2
        return float(self.ref_range_m * ratio**0.25)


def snr_from_strength(strength, slant_range_sq_m2, rcs_m2):
    """The radar equation from its constant: ``SNR = strength sigma / R^4`` (values,
    arrays or symbols)."""
    r_sq = slant_range_sq_m2 + _RANGE_FLOOR_M2
    return strength * rcs_m2 / (r_sq * r_sq)


def pd_from_constants(strength, log_pfa, slant_range_sq_m2, rcs_m2):
    """``Radar.pd`` from its constants as values or symbols (the NLP's parameters):
    ``Pfa ** (1 / (1 + strength sigma / R^4))``."""
    return ca.exp(log_pfa / (1.0 + snr_from_strength(strength, slant_range_sq_m2, rcs_m2)))


def _is_numeric(value) -> bool:
    return not isinstance(value, (ca.SX, ca.MX, ca.DM))
