"""The physics of one validated scenario, in SI units, behind one API.

Everything that asks what the radars see at a state goes through ``World``: the NLP's
symbolic detection Function, numeric detection along sampled states, the worst-aspect
detection the scheduler needs, and the coverage radii the feasibility proofs and the
figures draw.  A new radar effect (horizon, terrain) changes this module only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from radarplan.models.aircraft import N_STATE
from radarplan.models.fuel import FuelModel
from radarplan.models.geometry import relative_aspect, slant_range_sq
from radarplan.models.numeric import evaluate
from radarplan.models.radar import Radar, db_to_linear, network_pd
from radarplan.models.rcs import Peak, PeaksRcs, RcsModel, TableRcs, loudest_rcs_m2
from radarplan.scenario import PeaksRcsSpec, Scenario


class Detection(NamedTuple):
    """What the radar network sees: network Pd, and per radar its Pd, the RCS it sees
    (dBsm) and the cosine and sine of its azimuth from the nose."""

    pd_network: object
    pd: object
    rcs_dbsm: object
    cos_az: object
    sin_az: object


@dataclass(frozen=True)
class World:
    """Radars, RCS and fuel models of one scenario, plus detection Functions over them."""

    radars: tuple[Radar, ...]
    rcs: RcsModel
    fuel: FuelModel
    _functions: dict = field(default_factory=dict, compare=False, repr=False)

    def detection_function(self, rcs: RcsModel | None = None,
                           active: frozenset[int] | None = None) -> ca.Function:
        """state -> the five ``Detection`` outputs, built once per RCS model (and set of
        modelled radars) and kept: planning asks for it at every stage.  Radars left out
        of ``active`` see Pd 0 (see ``within_reach``)."""
        key = (rcs or self.rcs, active)
        # Peaks models compare by value, so equal models (quiet_rcs) share one Function.
        if key not in self._functions:
            self._functions[key] = self._build_detection(*key)
        return self._functions[key]

    def within_reach(self, box_m: tuple[float, float, float, float],
                     altitudes_m: tuple[float, float], pd_floor: float) -> frozenset[int]:
        """Radars that could see the aircraft with Pd above ``pd_floor`` somewhere in the
        box (x_lo, x_hi, y_lo, y_hi) at some altitude, at the loudest aspect.  The others
        add at most ``pd_floor`` each to the network Pd anywhere the aircraft can fly."""
        x_lo, x_hi, y_lo, y_hi = box_m
        loud = loudest_rcs_m2(self.rcs)
        keep = set()
        for k, r in enumerate(self.radars):
            dx = max(x_lo - r.x_m, 0.0, r.x_m - x_hi)
            dy = max(y_lo - r.y_m, 0.0, r.y_m - y_hi)
            dh = max(altitudes_m[0] - r.h_m, 0.0, r.h_m - altitudes_m[1])
            if r.pd(dx * dx + dy * dy + dh * dh, loud) > pd_floor:
                keep.add(k)
        return frozenset(keep)

    def detect(self, x, rcs: RcsModel | None = None,
               active: frozenset[int] | None = None) -> Detection:
        """Detection at states ``x``: a CasADi column, or a (6, n) numpy array (then the
        per-radar outputs are (radars, n) arrays and the network Pd an (n,) array)."""
        fn = self.detection_function(rcs, active)
        if isinstance(x, (ca.SX, ca.MX)):
            return Detection(*fn(x))
        x = np.asarray(x, dtype=float)
        n = 1 if x.ndim == 1 else x.shape[1]
        net, *rest = evaluate(fn, x)
        shape = (len(self.radars), n)
        return Detection(np.atleast_1d(net), *(np.reshape(r, shape) for r in rest))

    def pd_at_rcs(self, x: np.ndarray, rcs_m2: float) -> np.ndarray:
        """(radars, n) Pd of each radar if it saw an RCS of ``rcs_m2`` at states ``x``."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if not self.radars:
            return np.zeros((0, x.shape[1]))
        return np.vstack([r.pd(slant_range_sq(x[0], x[1], x[2], r.x_m, r.y_m, r.h_m), rcs_m2)
                          for r in self.radars])

    def coverage_radius_m(self, radar: int, pd: float, rcs_m2: float) -> float:
        """Slant range inside which radar ``radar`` alone sees Pd above ``pd``."""
        return self.radars[radar].range_for_pd(pd, rcs_m2)

    def surely_covered_m(self, radar: int, pd: float, rcs_m2: float,
                         altitudes_m: tuple[float, float]) -> float:
        """Horizontal distance from the site within which radar ``radar`` sees Pd above
        ``pd`` at every altitude in the range: what the infeasibility proofs may rely on."""
        r = self.radars[radar]
        slant = r.range_for_pd(pd, rcs_m2)
        dh = max(abs(altitudes_m[0] - r.h_m), abs(altitudes_m[1] - r.h_m))
        return math.sqrt(max(slant * slant - dh * dh, 0.0))

    def _build_detection(self, rcs: RcsModel, active: frozenset[int] | None) -> ca.Function:
        s = ca.SX.sym("state", N_STATE)
        pds, rcs_db, cos_list, sin_list = [], [], [], []
        for k, r in enumerate(self.radars):
            c, sn = relative_aspect(s[0], s[1], s[4], r.x_m, r.y_m)
            if active is not None and k not in active:
                pds.append(ca.SX(0.0))
                rcs_db.append(ca.SX(0.0))
            else:
                db = rcs.dbsm(c, sn)
                pds.append(r.pd(slant_range_sq(s[0], s[1], s[2], r.x_m, r.y_m, r.h_m),
                                10.0 ** (db / 10.0)))
                rcs_db.append(db)
            cos_list.append(c)
            sin_list.append(sn)
        pd_col = _col(pds)
        net = network_pd(pd_col) if pds else ca.SX(0.0)
        return ca.Function("detection", [s], [net, pd_col, _col(rcs_db), _col(cos_list),
                                              _col(sin_list)],
                           ["state"], list(Detection._fields))


def _col(items):
    return ca.vertcat(*items) if items else ca.SX(0, 1)


def build_world(scenario: Scenario) -> World:
    radars = tuple(
        Radar(name=r.name, x_m=r.x_km * 1e3, y_m=r.y_km * 1e3, h_m=r.altitude_m,
              ref_range_m=r.detection.range_km * 1e3,
              ref_rcs_m2=float(db_to_linear(r.detection.rcs_dbsm)),
              ref_pd=r.detection.pd, pfa=r.pfa)
        for r in scenario.radars)
    f = scenario.uav.fuel
    fuel = FuelModel(f.f1_per_mps2, f.f2_per_radps, tuple(f.k1), tuple(f.k2), tuple(f.k3),
                     f.flow_unit, f.abs_smoothing_radps)
    return World(radars, build_rcs(scenario), fuel)


def build_rcs(scenario: Scenario) -> RcsModel:
    spec = scenario.uav.rcs
    if isinstance(spec, PeaksRcsSpec):
        return PeaksRcs(spec.base_rcs_dbsm,
                        tuple(Peak(p.azimuth_deg, p.rcs_dbsm, p.width_deg) for p in spec.peaks),
                        spec.peak_shape, spec.width_meaning,
                        tuple(spec.base_cos_db), tuple(spec.base_sin_db))
    return TableRcs(spec._azimuth_deg, spec._rcs_dbsm)


def leg_lengths_km(scenario: Scenario) -> list[tuple[str, str, float]]:
    pts = scenario.route.points()
    return [(a.name, b.name, length / 1e3) for a, b, length in
            zip(pts, pts[1:], scenario.route.leg_lengths_m(), strict=False)]


def pd_half_ranges_km(world: World, radar: int, rcs_dbsm_list=(-20.0, -10.0, 0.0),
                      pd: float = 0.5) -> list[float]:
    return [world.coverage_radius_m(radar, pd, float(db_to_linear(v))) / 1e3
            for v in rcs_dbsm_list]


__all__ = ["Detection", "World", "build_world", "build_rcs", "leg_lengths_km",
           "pd_half_ranges_km"]
