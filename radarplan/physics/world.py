"""The physics of one validated scenario, in SI units, behind one API.

Everything that asks what the radars see at a state goes through ``World``: the NLP's
symbolic detection Function, numeric detection along sampled states, the worst-aspect
detection the scheduler needs, and the coverage radii the feasibility proofs and the
figures draw.  A new radar effect changes this module only.

The Earth (flat, or a sphere of effective radius k R_e) and the terrain hide the aircraft
from a radar below its lowest visible altitude.  The NLP sees a smooth visibility factor
on each radar's Pd (``models.earth.visibility_factor`` of the clearance above a spline of
that altitude); every numeric answer (the verifier's, the figures', the feasibility
proofs') uses the exact mask: the horizon formula, or a ray marched over the DEM.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from radarplan.inputs.scenario import PeaksRcsSpec, Scenario
from radarplan.physics.models.aircraft import N_STATE
from radarplan.physics.models.earth import Earth, visibility_factor
from radarplan.physics.models.fuel import FuelModel
from radarplan.physics.models.geometry import azimuth_deg, relative_aspect
from radarplan.physics.models.numeric import evaluate
from radarplan.physics.models.radar import Radar, db_to_linear, network_pd, pd_from_constants
from radarplan.physics.models.rcs import Peak, PeaksRcs, RcsModel, TableRcs, loudest_rcs_m2, quiet_rcs
from radarplan.physics.models.terrain import Dem

# Floor fields and the NLP's ground spline are sampled on at most this many points a
# side (the exact checks march the DEM at its own resolution).
SPLINE_POINTS = 240
# What the NLP takes of each radar as parameters (``World.radar_values``): its site, the
# radar equation's constant and ln Pfa.
RADAR_FIELDS = ("x_m", "y_m", "h_m", "strength", "log_pfa")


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
    earth: Earth = Earth()
    terrain: Dem | None = None
    _functions: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def masks(self) -> bool:
        """Whether anything can hide the aircraft from a radar."""
        return self.terrain is not None or not self.earth.flat

    def quiet_rcs(self) -> RcsModel:
        """The RCS without its peaks, built once: a table's is a new spline each time it is
        made, and a new model is a new detection Function."""
        if "quiet_rcs" not in self._functions:
            self._functions["quiet_rcs"] = quiet_rcs(self.rcs)
        return self._functions["quiet_rcs"]

    def radar_values(self) -> np.ndarray:
        """Every radar's ``RADAR_FIELDS``, radar after radar."""
        return np.array([v for r in self.radars for v in (
            r.x_m, r.y_m, r.h_m, r.strength, math.log(r.pfa))], dtype=float)

    def detection_function(self, rcs: RcsModel | None = None,
                           active: frozenset[int] | None = None,
                           smooth_mask: bool = True) -> ca.Function:
        """(state, radar values) -> the five ``Detection`` outputs, built once per RCS
        model (and set of modelled radars) and kept: planning asks for it at every stage.
        The radars' ``RADAR_FIELDS`` are an input, so that an NLP built on it takes them
        as parameters; the masks (horizon, terrain) are drawn from the sites as they are.
        Radars left out of ``active`` see Pd 0 (see ``within_reach``).  Without
        ``smooth_mask`` nothing hides the aircraft (the numeric paths apply the exact
        mask themselves)."""
        key = (rcs or self.rcs, active, smooth_mask and self.masks)
        # Peaks models compare by value, so equal models (quiet_rcs) share one Function.
        if key not in self._functions:
            self._functions[key] = self._build_detection(*key)
        return self._functions[key]

    def _numeric_detection(self, rcs: RcsModel | None, active) -> ca.Function:
        """state -> detection with the radars' values folded in: the verifier calls it at
        every step of its re-simulation, where a parameter input would cost a third."""
        key = ("numeric", rcs or self.rcs, active)
        if key not in self._functions:
            s = ca.SX.sym("state", N_STATE)
            fn = self.detection_function(rcs, active, smooth_mask=False)
            self._functions[key] = ca.Function("detection_numeric", [s],
                                               fn.call([s, ca.DM(self.radar_values())]))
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
               active: frozenset[int] | None = None, radar_values=None) -> Detection:
        """Detection at states ``x``: a CasADi column, or a (6, n) numpy array (then the
        per-radar outputs are (radars, n) arrays and the network Pd an (n,) array).
        ``radar_values`` (symbols, for the NLP) stand for ``radar_values()``."""
        if isinstance(x, (ca.SX, ca.MX)):
            values = ca.DM(self.radar_values()) if radar_values is None else radar_values
            return Detection(*self.detection_function(rcs, active)(x, values))
        x = np.asarray(x, dtype=float)
        n = 1 if x.ndim == 1 else x.shape[1]
        net, pd, *rest = evaluate(self._numeric_detection(rcs, active), x)
        shape = (len(self.radars), n)
        pd = np.reshape(pd, shape)
        if self.masks and self.radars:
            pd = pd * self.visible(np.reshape(x, (N_STATE, n)), pd)
            net = network_pd(pd)
        return Detection(np.atleast_1d(net), pd, *(np.reshape(r, shape) for r in rest))

    def visible(self, x: np.ndarray, pd: np.ndarray | None = None) -> np.ndarray:
        """(radars, n) exact line of sight from each radar to states ``x``.  Given the
        unmasked ``pd``, rays are marched only where a radar's Pd exceeds twice its Pfa
        (elsewhere hiding changes nothing the game counts)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        out = np.ones((len(self.radars), x.shape[1]), dtype=bool)
        for k, r in enumerate(self.radars):
            idx = np.arange(x.shape[1]) if pd is None else np.flatnonzero(pd[k] > 2 * r.pfa)
            if idx.size:
                out[k, idx] = x[2, idx] >= self._floor_m(k, x[0, idx], x[1, idx])
        return out

    def _floor_m(self, k: int, px, py) -> np.ndarray:
        """Exact lowest visible altitude from radar ``k`` at (px, py)."""
        r = self.radars[k]
        if self.terrain is not None:
            return self.terrain.los_floor(self.earth, (r.x_m, r.y_m, r.h_m), px, py)
        return self.earth.visible_floor_m((px - r.x_m) ** 2 + (py - r.y_m) ** 2, r.h_m)

    def pd_at_rcs(self, x: np.ndarray, rcs_m2: float) -> np.ndarray:
        """(radars, n) Pd of each radar if it saw an RCS of ``rcs_m2`` at states ``x``."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if not self.radars:
            return np.zeros((0, x.shape[1]))
        pd = np.vstack([r.pd(self._slant_range_sq(r, x[0], x[1], x[2]), rcs_m2)
                        for r in self.radars])
        return pd * self.visible(x, pd) if self.masks else pd

    def network_pd_headings(self, x: np.ndarray, headings, rcs: RcsModel,
                            step_deg: float = 0.25) -> np.ndarray:
        """(headings, n) network Pd at the positions of states ``x`` flown level at each
        heading, the RCS read from a ``step_deg`` table of ``rcs``: a grid's every
        heading at numpy speed (``detect`` per heading took 0.6 s on 35,000 points)."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        table_az = np.arange(0.0, 360.0 + step_deg, step_deg)
        table_db = rcs.dbsm_at(table_az)
        miss = np.ones((len(headings), x.shape[1]))
        ranges = [self._slant_range_sq(r, x[0], x[1], x[2]) for r in self.radars]
        seen = np.ones((len(self.radars), x.shape[1]), dtype=bool)
        if self.masks and self.radars:
            loud = float(db_to_linear(table_db.max()))
            seen = self.visible(x, np.vstack([r.pd(d, loud) for r, d in
                                              zip(self.radars, ranges, strict=True)]))
        for r, d, sight in zip(self.radars, ranges, seen, strict=True):
            for k, heading in enumerate(headings):
                az = azimuth_deg(*relative_aspect(x[0], x[1], heading, r.x_m, r.y_m))
                rcs_m2 = db_to_linear(np.interp(az, table_az, table_db))
                miss[k] *= 1.0 - r.pd(d, rcs_m2) * sight
        return 1.0 - miss

    def _slant_range_sq(self, r: Radar, x, y, h):
        return self.earth.slant_range_sq((x - r.x_m) ** 2 + (y - r.y_m) ** 2, r.h_m, h)

    def network_pd_grid(self, extent_m: tuple[float, float, float, float], altitude_m: float,
                        rcs_m2: float, n: int = 240, each: bool = False):
        """(gx, gy, network Pd) on an n x n grid over the extent (x_lo, x_hi, y_lo, y_hi)
        at one altitude, every radar seeing an RCS of ``rcs_m2``: what coverage is drawn
        from, in the figures and the map exports.  With ``each``, every radar's own Pd
        instead, (radars, n, n)."""
        x_lo, x_hi, y_lo, y_hi = extent_m
        gx, gy = np.meshgrid(np.linspace(x_lo, x_hi, n), np.linspace(y_lo, y_hi, n),
                             indexing="ij")
        states = np.zeros((N_STATE, gx.size))
        states[0], states[1], states[2] = gx.ravel(), gy.ravel(), altitude_m
        pd = self.pd_at_rcs(states, rcs_m2)
        if each:
            return gx, gy, pd.reshape(len(self.radars), *gx.shape)
        return gx, gy, network_pd(pd).reshape(gx.shape)

    def ground_m(self, x, y) -> np.ndarray:
        """Ground altitude under (x, y): the DEM's, or sea level."""
        return self.terrain.ground(x, y) if self.terrain is not None else 0.0 * np.asarray(x)

    def ground_spline(self) -> ca.Function:
        """The NLP's smooth ground, at or above the DEM (see models.terrain)."""
        xs, ys, stride = self._spline_grid()
        dem = self.terrain

        def pooled():
            from scipy.ndimage import maximum_filter  # 0.35 s to import; terrain only
            # Every DEM point between the spline's samples counts: the block's highest.
            return maximum_filter(dem.z, size=stride, mode="nearest")[::stride, ::stride]
        return dem.spline("ground", pooled, xs, ys)

    def _spline_grid(self):
        dem = self.terrain
        stride = max(1, math.ceil(max(dem.z.shape) / SPLINE_POINTS))
        return dem.xs[::stride], dem.ys[::stride], stride

    def _visibility(self, k: int, s, site) -> ca.SX:
        """The NLP's smooth visibility factor of radar ``k`` at state ``s``: over the
        sphere from its ``site`` (symbols), over terrain from a field drawn from the site
        as it is (a moved site is another field, so another NLP)."""
        if self.terrain is None:
            rx, ry, rh = site
            floor = self.earth.visible_floor_m((s[0] - rx) ** 2 + (s[1] - ry) ** 2, rh)
        else:
            xs, ys, _ = self._spline_grid()

            def floor_field():
                gx, gy = np.meshgrid(xs, ys, indexing="ij")
                field_m = self._floor_m(k, gx, gy).reshape(gx.shape)
                # Next to the site no ray sample lies between: the ground bounds it.
                return np.maximum(field_m, self.terrain.ground(gx, gy))
            floor = self.terrain.spline(f"floor_{k}", floor_field, xs, ys, err="low")(
                ca.vertcat(s[0], s[1]))
        return visibility_factor(s[2] - floor)

    def coverage_radius_m(self, radar: int, pd: float, rcs_m2: float) -> float:
        """Slant range inside which radar ``radar`` alone sees Pd above ``pd``."""
        return self.radars[radar].range_for_pd(pd, rcs_m2)

    def surely_covered_m(self, radar: int, pd: float, rcs_m2: float,
                         altitudes_m: tuple[float, float]) -> float:
        """Horizontal distance from the site within which radar ``radar`` sees Pd above
        ``pd`` at every altitude in the range: what the infeasibility proofs may rely on."""
        r = self.radars[radar]
        if self.terrain is not None:
            return 0.0   # a valley may hide the aircraft anywhere: nothing is sure
        slant = r.range_for_pd(pd, rcs_m2)
        dh = max(abs(altitudes_m[0] - r.h_m), abs(altitudes_m[1] - r.h_m))
        flat = math.sqrt(max(slant * slant - dh * dh, 0.0))
        if self.earth.flat:
            return flat
        # The sphere stretches ground distance by at most sqrt((R + h1)(R + h2)) / R, and
        # hides what lies past the horizon of the lowest altitude.
        big = self.earth.radius_m
        stretch = math.sqrt((big + max(r.h_m, 0.0)) * (big + max(altitudes_m[1], 0.0))) / big
        horizon = float(self.earth.horizon_m(r.h_m) + self.earth.horizon_m(altitudes_m[0]))
        return min(flat / stretch, horizon)

    def _build_detection(self, rcs: RcsModel, active: frozenset[int] | None,
                         masked: bool) -> ca.Function:
        s = ca.SX.sym("state", N_STATE)
        values = ca.SX.sym("radars", len(RADAR_FIELDS) * len(self.radars))
        pds, rcs_db, cos_list, sin_list = [], [], [], []
        for k in range(len(self.radars)):
            rx, ry, rh, strength, log_pfa = (values[len(RADAR_FIELDS) * k + j]
                                             for j in range(len(RADAR_FIELDS)))
            c, sn = relative_aspect(s[0], s[1], s[4], rx, ry)
            if active is not None and k not in active:
                pds.append(ca.SX(0.0))
                rcs_db.append(ca.SX(0.0))
            else:
                db = rcs.dbsm(c, sn)
                r_sq = self.earth.slant_range_sq((s[0] - rx) ** 2 + (s[1] - ry) ** 2, rh, s[2])
                pd = pd_from_constants(strength, log_pfa, r_sq, 10.0 ** (db / 10.0))
                pds.append(pd * self._visibility(k, s, (rx, ry, rh)) if masked else pd)
                rcs_db.append(db)
            cos_list.append(c)
            sin_list.append(sn)
        pd_col = _col(pds)
        net = network_pd(pd_col) if pds else ca.SX(0.0)
        return ca.Function("detection", [s, values], [net, pd_col, _col(rcs_db),
                                                      _col(cos_list), _col(sin_list)],
                           ["state", "radars"], list(Detection._fields))


def _col(items):
    return ca.vertcat(*items) if items else ca.SX(0, 1)


def build_world(scenario: Scenario) -> World:
    radars = tuple(
        Radar(name=r.name, x_m=r.x_km * 1e3, y_m=r.y_km * 1e3,
              h_m=(r.altitude_m or 0.0) + r.antenna_height_m,
              ref_range_m=r.detection.range_km * 1e3,
              ref_rcs_m2=float(db_to_linear(r.detection.rcs_dbsm)),
              ref_pd=r.detection.pd, pfa=r.pfa)
        for r in scenario.radars)
    f = scenario.uav.fuel
    fuel = FuelModel(f.f1_per_mps2, f.f2_per_radps, tuple(f.k1), tuple(f.k2), tuple(f.k3),
                     f.flow_unit, f.abs_smoothing_radps)
    w = scenario.world
    earth = Earth() if w.earth == "flat" else Earth.sphere(w.earth_k)
    terrain = Dem.on(w.terrain.grid) if w.terrain is not None else None
    return World(radars, build_rcs(scenario), fuel, earth, terrain)


def build_rcs(scenario: Scenario) -> RcsModel:
    spec = scenario.uav.rcs
    if isinstance(spec, PeaksRcsSpec):
        return PeaksRcs(spec.base_rcs_dbsm,
                        tuple(Peak(p.azimuth_deg, p.rcs_dbsm, p.width_deg) for p in spec.peaks),
                        spec.peak_shape, spec.width_meaning,
                        tuple(spec.base_cos_db), tuple(spec.base_sin_db))
    return TableRcs(*spec.table)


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
