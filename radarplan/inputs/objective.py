"""Objective terms, each registered once by name with its normaliser.

A term says what it integrates along a phase (if anything), what it adds to the
objective at a phase's end, normalised so a reasonable plan scores about 1 whatever the
route's length, and how it is measured on a flown trajectory (in its own unit, for the
summary and the Pareto sweeps).  Presets and sweeps address terms by name.  To add a
term: one ``register(Term(...))`` here, plus its tests.

The callables receive duck-typed helpers, so this module stays below the planner:
``models.pd(x)`` (network Pd) and ``models.fuel_rate(x, u)`` (kg/s) for integrands;
``refs`` with ``time_s``, ``fuel_kg`` and ``p`` for normalisers; ``flight`` with ``t``,
``pd_network``, ``fuel_kg``, ``phase_index`` and ``kinds`` (per phase) for measures;
``here`` with ``fuel_flow_kgps`` and ``pd`` (stealthy Pd, 0 in coverage) for the corridor
search's rate per second flown.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PhaseRole:
    """What a phase is to the objective: the mission's last, counted in the mean Pd."""

    is_last: bool
    counts_pd: bool
    n_pd_phases: int


@dataclass(frozen=True)
class Term:
    name: str
    unit: str
    description: str
    # (e, q, role, refs) -> normalised cost at a phase's end; q maps integrand names
    # to this phase's integrals.
    cost: Callable
    measure: Callable                 # (flight) -> value in ``unit``
    integrand: Callable | None = None  # (x, u, models) -> CasADi scalar
    reference: str = ""   # the ``refs`` field the measure is normalised by (none: 1)
    # (here, refs, mission_s) -> normalised cost of one second flown at a place, in the
    # units of ``cost`` (the mean stealth Pd as a time average over ``mission_s``).
    rate: Callable | None = None

    @property
    def key(self) -> str:
        """The term's name with its unit, as summaries and tables label it."""
        return f"{self.name}_{self.unit}" if self.unit else self.name


TERMS: dict[str, Term] = {}


def register(term: Term) -> Term:
    if term.name in TERMS:
        raise ValueError(f"objective term {term.name!r} registered twice")
    TERMS[term.name] = term
    return term


# The stealth term, the one term whose weight the planner reads itself (lead weights,
# corridor costs): named once.
PD_TERM = "stealth_pd"

def _time_cost(e, q, role, refs):
    return e.tf / refs.time_s if role.is_last else None


def _flight_time(flight) -> float:
    return float(flight.t[-1] - flight.t[0])


def _pd_cost(e, q, role, refs):
    if not role.counts_pd:
        return None
    return q[PD_TERM] / (e.tf - e.t0) / (role.n_pd_phases * refs.p)


def mean_stealth_pd(flight) -> float:
    """Mean over stealth phases of each phase's time-averaged network Pd (Eq. 10 / P)."""
    means = []
    for k, kind in enumerate(flight.kinds):
        if kind not in ("stealth", "free"):
            continue
        m = flight.phase_index == k
        if m.sum() >= 2:
            t = flight.t[m]
            means.append(float(np.trapezoid(flight.pd_network[m], t) / (t[-1] - t[0])))
    return float(np.mean(means)) if means else 0.0


def _fuel_cost(e, q, role, refs):
    return q["fuel"] / refs.fuel_kg


register(Term("fuel", "kg", "fuel burnt, over the straight route's at mid speed",
              _fuel_cost, lambda flight: float(flight.fuel_kg[-1]),
              integrand=lambda x, u, models: models.fuel_rate(x, u), reference="fuel_kg",
              rate=lambda here, refs, mission_s: here.fuel_flow_kgps / refs.fuel_kg))

register(Term(PD_TERM, "", "mean stealth-phase network Pd, over p_low", _pd_cost,
              mean_stealth_pd, integrand=lambda x, u, models: models.pd(x), reference="p",
              rate=lambda here, refs, mission_s: here.pd / (refs.p * mission_s)))
register(Term("time", "s", "flight time, over the straight route's at mid speed",
              _time_cost, _flight_time, reference="time_s",
              rate=lambda here, refs, mission_s: 1.0 / refs.time_s))

PRESETS: dict[str, dict[str, float]] = {
    "integrated": {"time": 1.0, PD_TERM: 1.0, "fuel": 1.0},
    "min_time": {"time": 1.0},
    # Detection alone leaves flight time free and costless (the optimum loiters far away
    # and IPOPT does not settle); a light time weight makes it well posed.
    "min_detection": {"time": 0.3, PD_TERM: 1.0},
    "min_fuel": {"fuel": 1.0},
}


def complete(weights: dict[str, float]) -> dict[str, float]:
    """Every registered term's weight, 0 for those ``weights`` leave out."""
    return {name: float(weights.get(name, 0.0)) for name in TERMS}


def integrand_names() -> list[str]:
    """Terms that integrate along each phase, in the order of the phase integrals."""
    return [name for name, term in TERMS.items() if term.integrand is not None]


def phase_cost(weights: dict, e, q: dict, role: PhaseRole, refs):
    """The weighted sum of every term's end-of-phase cost (None when nothing applies).
    Weights are numbers or symbols (the NLP's parameters: every term is then kept, so
    that one built NLP serves every weighting)."""
    total = None
    for name, w in weights.items():
        if isinstance(w, (int, float)) and not w:
            continue
        c = TERMS[name].cost(e, q, role, refs)
        if c is not None:
            total = w * c if total is None else total + w * c
    return total


def flown_value(weights: dict[str, float], flight, refs) -> float:
    """The objective measured on a flight: each term's measure over its normaliser,
    weighted (the NLP's value less its small control-effort term)."""
    def scale(term: Term) -> float:
        return getattr(refs, term.reference) if term.reference else 1.0
    return sum(w * TERMS[name].measure(flight) / scale(TERMS[name])
               for name, w in weights.items() if w)


def rate_per_second(weights: dict[str, float], here, refs, mission_s: float):
    """The weighted objective of one second flown at ``here`` (the corridor search's
    edge cost); terms without a rate add nothing."""
    total = 0.0
    for name, w in weights.items():
        if w and TERMS[name].rate is not None:
            total = total + w * TERMS[name].rate(here, refs, mission_s)
    return total


def measure_all(flight) -> dict[str, float]:
    """Every term measured on a flight, keyed by ``Term.key``."""
    return {term.key: term.measure(flight) for term in TERMS.values()}
