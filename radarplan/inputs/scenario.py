"""Scenario schema: the single source of truth for the YAML format.

Field names carry their unit (``x_km``, ``altitude_m``, ``t_loss_s``); everything is
converted to SI by the code that builds the models.  Unknown keys are errors.
Checks that involve several fields (bounds ordered, names unique, route points
distinct and off radar sites, RCS tables readable) live in ``cross_checks`` so each
problem can name the exact field it concerns.
"""

from __future__ import annotations

import difflib
import enum
import math
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Discriminator, Field, PrivateAttr, Tag

from radarplan.common.text import has_control
from radarplan.inputs.objective import PRESETS, TERMS, complete
from radarplan.inputs.paper import PAPER_K1, PAPER_K2, PAPER_K3, PAPER_PEAK_WIDTH_DEG, PAPER_PEAKS

# Horizontal distances below these count as "the same place".
SAME_POINT_KM = 1e-3
ON_RADAR_SITE_KM = 0.1
# What a scenario may hold: a theatre of half the Earth's circumference, altitudes from
# below the Dead Sea to the stratosphere, times up to a year.  Past these, products in the
# radar equation and the scaling of the NLP overflow or lose every digit.
MAX_EXTENT_KM = 20_000.0
ALTITUDE_RANGE_M = (-1_000.0, 100_000.0)
MAX_TIME_S = 3.2e7
MAX_SPEED_MPS = 10_000.0
MAX_LOAD_FACTOR = 100.0
# Each radar adds its own terms to every node of the NLP: 200 keeps a solve within the
# machine's memory (48 radars measured at 165 MB; 10,000 reached 7.4 GB before it stopped).
MAX_RADARS = 200
MAX_WAYPOINTS = 100
DBSM_MIN, DBSM_MAX = -100.0, 100.0
MIN_EXPOSURE_S = 0.5   # the shortest exposure phase the planner schedules
# Radar names become CSV columns pd_<name>, ...; this one would collide with pd_network.
RESERVED_RADAR_NAMES = frozenset({"network"})


def _open_probability(value: float) -> float:
    if not 0.0 < value < 1.0:
        raise ValueError(f"must be between 0 and 1, exclusive (got {value:g})")
    return value


def _probability_upto_one(value: float) -> float:
    if not 0.0 < value <= 1.0:
        raise ValueError(f"must be greater than 0 and at most 1 (got {value:g})")
    return value


def _positive(value: float) -> float:
    if not value > 0.0:
        raise ValueError(f"must be greater than 0 (got {value:g})")
    return value


def _non_negative(value: float) -> float:
    if not value >= 0.0:
        raise ValueError(f"must be 0 or greater (got {value:g})")
    return value


def _plain_text(value: str) -> str:
    if has_control(value):
        raise ValueError("must not contain control characters (escapes, tabs, newlines)")
    return value


# Strict: YAML's yes/no/true/false are not numbers, nor is a quoted "5".
Number = Annotated[float, Field(strict=True)]
Whole = Annotated[int, Field(strict=True)]
# The validators word the errors; the schema extras say the same bounds to an editor
# (``radarplan schema``).
Probability = Annotated[Number, AfterValidator(_open_probability),
                        Field(json_schema_extra={"exclusiveMinimum": 0, "exclusiveMaximum": 1})]
ProbabilityUpToOne = Annotated[Number, AfterValidator(_probability_upto_one),
                               Field(json_schema_extra={"exclusiveMinimum": 0, "maximum": 1})]
Positive = Annotated[Number, AfterValidator(_positive),
                     Field(json_schema_extra={"exclusiveMinimum": 0})]
NonNegative = Annotated[Number, AfterValidator(_non_negative),
                        Field(json_schema_extra={"minimum": 0})]
Km = Annotated[Number, Field(ge=-MAX_EXTENT_KM, le=MAX_EXTENT_KM)]
Altitude = Annotated[Number, Field(ge=ALTITUDE_RANGE_M[0], le=ALTITUDE_RANGE_M[1])]
Seconds = Annotated[Positive, Field(le=MAX_TIME_S)]
Speed = Annotated[Positive, Field(le=MAX_SPEED_MPS)]
LoadFactor = Annotated[Number, Field(ge=-MAX_LOAD_FACTOR, le=MAX_LOAD_FACTOR)]
Angle = Annotated[Number, Field(ge=-360.0, le=360.0)]
Coefficient = Annotated[Number, Field(ge=-1e9, le=1e9)]
# Cubic polynomial coefficients, highest power first.
Cubic = Annotated[list[Coefficient], Field(min_length=4, max_length=4)]
# 1e-10 to 1e10 m^2: beyond any aircraft, and far inside what floats represent.
Dbsm = Annotated[Number, Field(ge=DBSM_MIN, le=DBSM_MAX)]
Name = Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.\-]+$")]
Label = Annotated[str, Field(max_length=64), AfterValidator(_plain_text)]
Latitude = Annotated[Number, Field(ge=-90.0, le=90.0)]
Longitude = Annotated[Number, Field(ge=-180.0, le=180.0)]
FileName = Annotated[str, Field(min_length=1, max_length=255), AfterValidator(_plain_text)]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=False)


class DetectionReference(Strict):
    """A target of ``rcs_dbsm`` at slant range ``range_km`` is detected with ``pd``."""

    range_km: Annotated[Positive, Field(le=MAX_EXTENT_KM)]
    rcs_dbsm: Dbsm
    pd: Probability


class Placed(Strict):
    """A place given in the local frame (x_km, y_km) or on the globe (lat_deg, lon_deg,
    which need the scenario's origin); the loader fills x_km/y_km from lat/lon."""

    x_km: Km | None = None
    y_km: Km | None = None
    lat_deg: Latitude | None = None
    lon_deg: Longitude | None = None
    _geodetic: bool = PrivateAttr(default=False)


class Origin(Strict):
    """The local frame's origin (x = y = 0); altitudes stay above mean sea level."""

    lat_deg: Latitude
    lon_deg: Longitude
    alt_m: Altitude = 0.0

    def frame(self):
        """The local frame (radarplan.inputs.geodesy.LocalFrame) centred here."""
        from radarplan.inputs.geodesy import LocalFrame  # pyproj: 0.1 s to import
        return LocalFrame(self.lat_deg, self.lon_deg, self.alt_m)


DEFAULT_ANTENNA_HEIGHT_M = 10.0


class RadarSpec(Placed):
    name: Name
    band: Label = ""
    # The site's ground altitude: from the terrain when left out (sea level without one).
    altitude_m: Altitude | None = None
    antenna_height_m: Annotated[NonNegative, Field(le=10_000.0)] = DEFAULT_ANTENNA_HEIGHT_M
    detection: DetectionReference
    pfa: Probability = 1e-6
    role: Label | None = None


class ThreatSpec(RadarSpec):
    """A radar the aircraft learns of in flight (``radarplan simulate``): it radiates from
    ``appears_at_s`` (mission time) on, until ``disappears_at_s`` if given."""

    appears_at_s: Annotated[NonNegative, Field(le=MAX_TIME_S)]
    disappears_at_s: Seconds | None = None

    def radiates(self, t: float) -> bool:
        return self.appears_at_s <= t and (self.disappears_at_s is None or
                                           t < self.disappears_at_s)


# A horizon manoeuvre holds a sweep's new arc 20 s and hands over 5 s before its end.
MIN_HORIZON_S = 30.0


class ReplanSpec(Strict):
    """In-flight re-planning (``radarplan simulate``)."""

    # A re-plan is computed from the state the current plan reaches deadline_s after the
    # threat appears, and flown from there only if it verified within that time.
    deadline_s: Annotated[Positive, Field(le=3600.0)] = 1.0
    # When no re-plan is ready by then, and the current plan would lose against what is
    # known: a turn away, flown this long while the rest is re-planned from its end
    # (0, the default: fly the current plan on; see docs/planner.md for how it fares).
    fallback_s: Annotated[NonNegative, Field(le=3600.0)] = 0.0
    # The receding-horizon manoeuvre flown first: this long in stealth (with at most one
    # short exposure, sweeping the new threat across an RCS peak), while the rest of the
    # route is re-planned from its end (0: re-plan the whole rest at once).
    horizon_s: Annotated[NonNegative, Field(le=600.0)] = 60.0
    # What a re-plan's time is on the simulated clock: counted, its counted work (the
    # same on any machine, docs/planner.md "Budget"); wall, the time it took here.
    clock: Literal["counted", "wall"] = "counted"


class DetectionDefaults(Strict):
    range_km: Annotated[Positive, Field(le=MAX_EXTENT_KM)] | None = None
    rcs_dbsm: Dbsm | None = None
    pd: Probability | None = None


class RadarDefaults(Strict):
    """What a radar file's rows leave out."""

    band: Label | None = None
    altitude_m: Altitude | None = None
    antenna_height_m: Annotated[NonNegative, Field(le=10_000.0)] | None = None
    pfa: Probability | None = None
    role: Label | None = None
    detection: DetectionDefaults | None = None


class RadarFile(Strict):
    """Radar sites from a CSV or GeoJSON file beside the scenario (radarplan.inputs.radar_sites)."""

    file: FileName
    defaults: RadarDefaults = Field(default_factory=RadarDefaults)


class StartPoint(Placed):
    name: Name = "start"
    altitude_m: Altitude
    speed_mps: Speed | None = None
    heading_deg: Angle | None = None
    gamma_deg: Angle | None = None   # flight-path angle at the start (re-plans fix it)


class PhaseKind(enum.StrEnum):
    """Kinds of phase of a plan; ``free`` carries no radar rule (no-rules solves)."""

    STEALTH = "stealth"
    EXPOSURE = "exposure"
    FREE = "free"


# What a scenario's manual ``phases:`` may name.
ManualPhaseKind = Literal["stealth", "exposure"]


class Waypoint(Placed):
    name: Name
    altitude_m: Altitude | None = None
    # The phases of the leg that ends here, in order; overrides the scheduler.
    phases: Annotated[list[ManualPhaseKind], Field(max_length=50)] | None = None
    arrival_max_s: Seconds | None = None


class EndPoint(Waypoint):
    name: Name = "end"


class Route(Strict):
    start: StartPoint
    waypoints: Annotated[list[Waypoint], Field(max_length=MAX_WAYPOINTS)] = []
    end: EndPoint
    max_duration_s: Seconds | None = None

    def points(self) -> list[StartPoint | Waypoint | EndPoint]:
        return [self.start, *self.waypoints, self.end]

    def points_m(self) -> list[tuple[float, float]]:
        """Horizontal positions of the route points, in metres."""
        return [(p.x_km * 1e3, p.y_km * 1e3) for p in self.points()]

    def leg_lengths_m(self) -> list[float]:
        pts = self.points_m()
        return [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(pts, pts[1:], strict=False)]

    def length_m(self) -> float:
        """The straight route's length through every point."""
        return sum(self.leg_lengths_m())

    def leg_headings_rad(self) -> list[float]:
        """Direction of each straight leg, counter-clockwise from east."""
        pts = self.points_m()
        return [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in zip(pts, pts[1:], strict=False)]


class PeakSpec(Strict):
    azimuth_deg: Angle
    rcs_dbsm: Dbsm
    width_deg: Annotated[Number, Field(gt=0.0, lt=180.0)]


class PeaksRcsSpec(Strict):
    model: Literal["peaks"] = "peaks"
    base_rcs_dbsm: Dbsm = -20.0
    base_cos_db: Annotated[list[Dbsm], Field(max_length=20)] = []
    base_sin_db: Annotated[list[Dbsm], Field(max_length=20)] = []
    peak_shape: Literal["gaussian", "lorentzian"] = "gaussian"
    width_meaning: Literal["fwhm", "full_width_10db", "sigma"] = "fwhm"
    peaks: Annotated[list[PeakSpec], Field(max_length=50)] = Field(default_factory=lambda: [
        PeakSpec(azimuth_deg=a, rcs_dbsm=r, width_deg=PAPER_PEAK_WIDTH_DEG)
        for a, r in PAPER_PEAKS])


class TableRcsSpec(Strict):
    """A measured RCS: a CSV file beside the scenario, or the same columns inline."""

    model: Literal["table"]
    file: Annotated[str, Field(min_length=1, max_length=255),
                    AfterValidator(_plain_text)] | None = None
    azimuth_deg: Annotated[list[Number], Field(max_length=100_000)] | None = None
    rcs_dbsm: Annotated[list[Number], Field(max_length=100_000)] | None = None
    _azimuth_deg: list[float] = PrivateAttr(default_factory=list)
    _rcs_dbsm: list[float] = PrivateAttr(default_factory=list)
    _sha256: str | None = PrivateAttr(default=None)

    def attach(self, azimuth_deg: list[float], rcs_dbsm: list[float],
               sha256: str | None = None) -> None:
        """The table as checked by the loader (and the SHA-256 of its file's bytes)."""
        self._azimuth_deg, self._rcs_dbsm = list(azimuth_deg), list(rcs_dbsm)
        if sha256 is not None:
            self._sha256 = sha256

    @property
    def table(self) -> tuple[list[float], list[float]]:
        """(azimuths in degrees, RCS in dBsm) as checked, from 0 to 360."""
        return self._azimuth_deg, self._rcs_dbsm

    @property
    def sha256(self) -> str | None:
        """Of the file the table was read from; None when inline."""
        return self._sha256


def _rcs_model(value) -> str | None:
    """The RCS union's tag; ``model`` may be left out for the peaks model."""
    if isinstance(value, dict):
        tag = value.get("model", "peaks")
        return tag if tag in ("peaks", "table") else None
    return getattr(value, "model", None)


# Fields holding a tagged union: validation errors inside them carry the tag in their loc.
UNION_FIELDS = frozenset({"rcs"})


class FuelSpec(Strict):
    f1_per_mps2: Coefficient = 0.05
    f2_per_radps: Coefficient = 3.18
    flow_unit: Literal["lb_per_h", "kg_per_h", "kg_per_s"] = "lb_per_h"
    k1: Cubic = list(PAPER_K1)
    k2: Cubic = list(PAPER_K2)
    k3: Cubic = list(PAPER_K3)
    abs_smoothing_radps: Positive = 1e-4


class UavSpec(Strict):
    speed_min_mps: Speed = 165.0
    speed_max_mps: Speed = 232.0
    n_x_min: LoadFactor = -2.0
    n_x_max: LoadFactor = 2.0
    n_y_min: LoadFactor = -4.0
    n_y_max: LoadFactor = 4.0
    n_h_min: LoadFactor = -4.0
    n_h_max: LoadFactor = 4.0
    altitude_min_m: Altitude = 100.0
    altitude_max_m: Altitude = 6000.0
    gamma_min_deg: Annotated[Number, Field(ge=-89.0, le=89.0)] = -30.0
    gamma_max_deg: Annotated[Number, Field(ge=-89.0, le=89.0)] = 30.0
    # Terrain clearance, held where the world has terrain.
    min_agl_m: Annotated[NonNegative, Field(le=10_000.0)] = 100.0
    rcs: Annotated[Annotated[PeaksRcsSpec, Tag("peaks")] | Annotated[TableRcsSpec, Tag("table")],
                   Discriminator(_rcs_model)] = Field(default_factory=PeaksRcsSpec)
    fuel: FuelSpec = Field(default_factory=FuelSpec)


class GameSpec(Strict):
    t_search_s: Annotated[NonNegative, Field(le=MAX_TIME_S)] = 8.0
    t_resp_s: Annotated[NonNegative, Field(le=MAX_TIME_S)] = 7.0
    t_loss_s: Seconds = 60.0
    p_low: Probability = 0.2
    p_high: ProbabilityUpToOne = 1.0

    @property
    def t_exposure_s(self) -> float:
        return self.t_search_s + self.t_resp_s


class ObjectiveSpec(Strict):
    """A preset, or weights on named, normalised objective terms (see radarplan.inputs.objective)."""

    preset: Literal[tuple(PRESETS)] | None = None  # type: ignore[valid-type]
    weights: Annotated[dict[str, Annotated[NonNegative, Field(le=1e6)]],
                       Field(max_length=50)] | None = None

    def resolved(self) -> dict[str, float]:
        """Every registered term's weight (0 for terms the weights leave out)."""
        return complete(PRESETS[self.preset or "integrated"] if self.weights is None
                        else self.weights)


class SolverSpec(Strict):
    # The collocation: lg, Gauss (the paper's GPM), or lgr, Radau (docs/ocp.md).
    method: Literal["lg", "lgr"] = "lg"
    nodes_per_phase: Annotated[Whole, Field(ge=3, le=200)] = 12
    intervals_per_phase: Annotated[Whole, Field(ge=1, le=50)] = 1
    tolerance: Annotated[Number, Field(gt=0.0, lt=1.0)] = 1e-6
    # IPOPT reads it as a C int: beyond 2^31 - 1 it would wrap negative.
    max_iterations: Annotated[Whole, Field(ge=1, le=2**31 - 1)] = 3000
    # A wall-clock net for each solve (None: only the run's, 4 x the planning budget).  A
    # net fires on a slow or loaded machine, and the result says so (stopped_by).
    max_wall_time_s: Seconds | None = None
    mesh_max_rounds: Annotated[Whole, Field(ge=0, le=20)] = 3
    schedule_candidates: Annotated[Whole, Field(ge=1, le=50)] = 3
    # until_won: stop at the first candidate whose plan verifies as won; all: solve every
    # candidate and keep the best won plan (neighbouring schedules often reach the same plan).
    candidate_search: Literal["until_won", "all"] = "until_won"
    # Candidates solved at once in worker processes (0: one per core not planning the
    # route leg by leg beside them; 1: in this process); the plan kept is the one a serial
    # search keeps.  1 by default: on the corpus, workers won nothing more in an A/B run
    # (docs/performance.md).
    candidate_jobs: Annotated[Whole, Field(ge=0, le=64)] = 1
    # The whole planning run's budget: each solve gets what is left of it (at most
    # max_wall_time_s); when it is spent the best verified plan so far is returned.
    planning_budget_s: Seconds = 900.0
    # Above 1: the corridor search's best this many corridors are planned too, unless one
    # is the first plan's or cannot beat it (planner/pipeline.py); the best plan is kept.
    corridors: Annotated[Whole, Field(ge=1, le=10)] = 1
    # The corridors after the first planned at once in worker processes (0: one per core).
    corridor_jobs: Annotated[Whole, Field(ge=0, le=64)] = 0
    # legs: a route of several legs is planned a leg at a time first, the legs' plans
    # joined and solved as one route (planner/legs.py); whole: as one route from the start.
    decompose: Literal["legs", "whole"] = "legs"
    waypoint_tolerance_m: Annotated[Positive, Field(le=1e6)] = 500.0


class TerrainSpec(Strict):
    """A DEM beside the scenario: an ESRI ASCII grid (.asc, metres in the scenario's
    frame) or a GeoTIFF (.tif, any CRS, reprojected to the frame; needs the origin)."""

    file: FileName
    _grid: object = PrivateAttr(default=None)
    _sha256: str | None = PrivateAttr(default=None)

    def attach(self, grid, sha256: str) -> None:
        """The DEM as read and checked by the loader, and the SHA-256 of its bytes."""
        self._grid, self._sha256 = grid, sha256

    @property
    def grid(self):
        """The DEM (radarplan.inputs.grid.Grid); None before the loader read it."""
        return self._grid

    @property
    def sha256(self) -> str | None:
        return self._sha256


class WorldSpec(Strict):
    earth: Literal["sphere", "flat"] = "sphere"
    # Effective Earth radius factor: 4/3 is standard atmospheric refraction.
    earth_k: Annotated[Number, Field(ge=0.5, le=10.0)] = 4.0 / 3.0
    terrain: TerrainSpec | None = None


class Scenario(Strict):
    name: Name
    description: Annotated[str, Field(max_length=2000), AfterValidator(_plain_text)] = ""
    origin: Origin | None = None
    world: WorldSpec = Field(default_factory=WorldSpec)
    radars: Annotated[list[RadarSpec], Field(max_length=MAX_RADARS)] = []
    radar_files: Annotated[list[RadarFile], Field(max_length=20)] = []
    threats: Annotated[list[ThreatSpec], Field(max_length=MAX_RADARS)] = []
    replan: ReplanSpec = Field(default_factory=ReplanSpec)
    route: Route
    uav: UavSpec = Field(default_factory=UavSpec)
    game: GameSpec = Field(default_factory=GameSpec)
    objective: ObjectiveSpec = Field(default_factory=ObjectiveSpec)
    solver: SolverSpec = Field(default_factory=SolverSpec)
    _notes: list[str] = PrivateAttr(default_factory=list)

    @property
    def notes(self) -> list[str]:
        """What loading did that the user should hear of (sites pruned, ...)."""
        return self._notes


Loc = tuple[str | int, ...]


def cross_checks(s: Scenario) -> list[tuple[Loc, str]]:
    """Problems that involve several fields, each with the location it concerns."""
    problems = _place(s)
    if problems:
        return problems
    problems += _check_bounds(s)
    problems += _check_names(s)
    problems += _check_route(s)
    problems += _check_objective(s.objective)
    problems += _check_manual_phases(s)
    for field_name in ("radars", "threats"):
        for i, radar in enumerate(getattr(s, field_name)):
            if radar.detection.pd <= radar.pfa:
                problems.append((((field_name, i, "detection", "pd")),
                                 f"must exceed the radar's pfa {radar.pfa:g} (got "
                                 f"{radar.detection.pd:g})"))
    horizon = s.replan.horizon_s
    if 0.0 < horizon < MIN_HORIZON_S:
        problems.append((("replan", "horizon_s"), f"must be 0 (no horizon manoeuvre) or at "
                                                  f"least {MIN_HORIZON_S:g} s (got {horizon:g})"))
    for i, threat in enumerate(s.threats):
        if threat.disappears_at_s is not None and threat.disappears_at_s <= threat.appears_at_s:
            problems.append((("threats", i, "disappears_at_s"),
                             f"must come after appears_at_s {threat.appears_at_s:g} s "
                             f"(got {threat.disappears_at_s:g})"))
    if s.game.t_exposure_s < MIN_EXPOSURE_S:
        problems.append((("game", "t_search_s"),
                         f"t_search_s + t_resp_s must be at least {MIN_EXPOSURE_S:g} s, the "
                         f"shortest exposure (got {s.game.t_exposure_s:g})"))
    if s.game.p_low >= s.game.p_high:
        problems.append((("game", "p_low"),
                         f"must be below p_high {s.game.p_high:g} (got {s.game.p_low:g})"))
    if isinstance(s.uav.rcs, PeaksRcsSpec):
        problems += _check_peaks(s.uav.rcs)
    else:
        rcs = s.uav.rcs
        inline = rcs.azimuth_deg is not None or rcs.rcs_dbsm is not None
        if (rcs.file is None) == (not inline):
            problems.append((("uav", "rcs"), "give either file or the azimuth_deg and "
                                             "rcs_dbsm columns, not both or neither"))
        elif inline and (rcs.azimuth_deg is None or rcs.rcs_dbsm is None or
                         len(rcs.azimuth_deg) != len(rcs.rcs_dbsm)):
            problems.append((("uav", "rcs", "rcs_dbsm"), "azimuth_deg and rcs_dbsm need one "
                                                         "value each per row"))
    return problems


def _place(s: Scenario) -> list[tuple[Loc, str]]:
    """Each place given one way, x/y or lat/lon; lat/lon ones put in the local frame."""
    out: list[tuple[Loc, str]] = []
    located = [(("radars", i), r) for i, r in enumerate(s.radars)] + \
        [(("threats", i), r) for i, r in enumerate(s.threats)] + list(route_locs(s))
    frame = None
    for loc, p in located:
        local = (p.x_km is not None, p.y_km is not None)
        globe = (p.lat_deg is not None, p.lon_deg is not None)
        if any(local) and any(globe):
            out.append(((*loc, "lat_deg" if globe[0] else "lon_deg"),
                        "give x_km/y_km or lat_deg/lon_deg, not both"))
        elif not any(local) and not any(globe):
            out.append((loc, "needs a place: x_km and y_km, or lat_deg and lon_deg"))
        elif any(local) and not all(local):
            out.append(((*loc, "y_km" if local[0] else "x_km"), "required field is missing "
                        "(x_km and y_km go together)"))
        elif any(globe) and not all(globe):
            out.append(((*loc, "lon_deg" if globe[0] else "lat_deg"), "required field is "
                        "missing (lat_deg and lon_deg go together)"))
        elif all(globe):
            if s.origin is None:
                out.append(((*loc, "lat_deg"), "lat_deg/lon_deg need the scenario's origin "
                                               "(origin: {lat_deg: ..., lon_deg: ...})"))
                continue
            if frame is None:
                frame = s.origin.frame()
            x, y = frame.to_local(p.lat_deg, p.lon_deg)
            if not (math.isfinite(x) and math.isfinite(y)) or \
                    max(abs(float(x)), abs(float(y))) > MAX_EXTENT_KM * 1e3:
                out.append(((*loc, "lat_deg"), f"lies more than {MAX_EXTENT_KM:g} km from "
                                               "the origin"))
                continue
            p.x_km, p.y_km = float(x) / 1e3, float(y) / 1e3
            p._geodetic = True
    return out


def _check_bounds(s: Scenario) -> list[tuple[Loc, str]]:
    u = s.uav
    pairs = [("speed_min_mps", "speed_max_mps"), ("n_x_min", "n_x_max"),
             ("n_y_min", "n_y_max"), ("n_h_min", "n_h_max"),
             ("altitude_min_m", "altitude_max_m"), ("gamma_min_deg", "gamma_max_deg")]
    out = []
    for lo, hi in pairs:
        if getattr(u, lo) >= getattr(u, hi):
            out.append((("uav", lo), f"must be below {hi} {getattr(u, hi):g} "
                                     f"(got {getattr(u, lo):g})"))
    # Level flight needs n_h = cos(gamma) = 1 and a straight leg needs n_x = sin(gamma) = 0.
    if not u.n_h_min <= 1.0 <= u.n_h_max:
        out.append((("uav", "n_h_min"), "the range n_h_min..n_h_max must contain 1 "
                                        "(level flight needs n_h = 1)"))
    if not u.n_x_min <= 0.0 <= u.n_x_max:
        out.append((("uav", "n_x_min"), "the range n_x_min..n_x_max must contain 0 "
                                        "(steady flight needs n_x = 0)"))
    if not u.gamma_min_deg <= 0.0 <= u.gamma_max_deg:
        out.append((("uav", "gamma_min_deg"), "the range gamma_min_deg..gamma_max_deg "
                                              "must contain 0 (level flight)"))
    start = s.route.start
    if start.gamma_deg is not None and not u.gamma_min_deg <= start.gamma_deg <= u.gamma_max_deg:
        out.append((("route", "start", "gamma_deg"),
                    f"must lie within the uav flight-path angle bounds {u.gamma_min_deg:g}.."
                    f"{u.gamma_max_deg:g} deg (got {start.gamma_deg:g})"))
    if start.speed_mps is not None and not u.speed_min_mps <= start.speed_mps <= u.speed_max_mps:
        out.append((("route", "start", "speed_mps"),
                    f"must lie within the uav speed bounds {u.speed_min_mps:g}.."
                    f"{u.speed_max_mps:g} m/s (got {start.speed_mps:g})"))
    for loc, point in route_locs(s):
        if point.altitude_m is not None and not (
                u.altitude_min_m <= point.altitude_m <= u.altitude_max_m):
            out.append(((*loc, "altitude_m"),
                        f"must lie within the uav altitude bounds {u.altitude_min_m:g}.."
                        f"{u.altitude_max_m:g} m (got {point.altitude_m:g})"))
    return out


def flight_box_m(s: Scenario) -> tuple[float, float, float, float]:
    """(x_lo, x_hi, y_lo, y_hi) of the area the planner may fly in: the route points' box
    widened by its own span, at least 100 km, on every side."""
    xs = [p.x_km * 1e3 for p in s.route.points()]
    ys = [p.y_km * 1e3 for p in s.route.points()]
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1e4)
    margin = max(1e5, span)
    return min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin


def route_locs(s: Scenario):
    yield ("route", "start"), s.route.start
    for i, w in enumerate(s.route.waypoints):
        yield ("route", "waypoints", i), w
    yield ("route", "end"), s.route.end


def _check_names(s: Scenario) -> list[tuple[Loc, str]]:
    out = []
    seen: dict[str, str] = {}
    for field_name in ("radars", "threats"):
        for i, r in enumerate(getattr(s, field_name)):
            if r.name in RESERVED_RADAR_NAMES:
                out.append(((field_name, i, "name"), f"{r.name!r} is reserved (it would "
                                                     "collide with the pd_network column)"))
            if r.name in seen:
                out.append(((field_name, i, "name"),
                            f"duplicate radar name {r.name!r} (also {seen[r.name]})"))
            seen.setdefault(r.name, f"{field_name}[{i}]")
    names: dict[str, Loc] = {}
    for loc, point in route_locs(s):
        # The end may share the start's name and place (a return to base).
        if point.name in names and not (loc == ("route", "end") and
                                        names[point.name] == ("route", "start")):
            out.append(((*loc, "name"), f"duplicate route point name {point.name!r}"))
        names.setdefault(point.name, loc)
    return out


def _check_route(s: Scenario) -> list[tuple[Loc, str]]:
    out = []
    located = list(route_locs(s))
    for (_, a), (loc_b, b) in zip(located, located[1:], strict=False):
        if math.hypot(b.x_km - a.x_km, b.y_km - a.y_km) < SAME_POINT_KM:
            out.append(((*loc_b, "x_km"),
                        f"{b.name!r} is at the same place as the previous route point "
                        f"{a.name!r}; consecutive route points must be distinct"))
    for k, (loc, point) in enumerate(located):
        for kind, radar in [*(("radar", r) for r in s.radars),
                            *(("threat", r) for r in s.threats)]:
            d = math.hypot(point.x_km - radar.x_km, point.y_km - radar.y_km)
            if d < ON_RADAR_SITE_KM:
                leg = "" if k == 0 else f"leg {k} ({located[k - 1][1].name} -> {point.name}): "
                out.append(((*loc, "x_km"),
                            f"{leg}{point.name!r} lies on the site of {kind} {radar.name!r} "
                            f"({d * 1000:.0f} m away): no plan can pass it, and the aspect "
                            f"to it is undefined"))
    return out


def _check_manual_phases(s: Scenario) -> list[tuple[Loc, str]]:
    out = []
    legs = [(loc, p) for loc, p in route_locs(s) if loc != ("route", "start")]
    previous = None
    for loc, point in legs:
        kinds = point.phases
        if kinds is None:
            previous = "stealth"
            continue
        if not kinds:
            out.append(((*loc, "phases"), "give at least one phase for the leg"))
            continue
        if previous is None and kinds[0] != "stealth":
            out.append(((*loc, "phases"), "the first phase after take-off must be stealth"))
        for a, b in zip([previous, *kinds], kinds, strict=False):
            if a == b == "exposure":
                out.append(((*loc, "phases"), "two exposures in a row are one exposure; put a "
                                              "stealth phase between them"))
                break
        previous = kinds[-1]
    return out


def _check_objective(o: ObjectiveSpec) -> list[tuple[Loc, str]]:
    if o.weights is None:
        return []
    if o.preset is not None:
        return [(("objective", "preset"), "give either a preset or weights, not both")]
    out: list[tuple[Loc, str]] = []
    for name in o.weights:
        if name not in TERMS:
            hint = difflib.get_close_matches(name, list(TERMS), n=1)
            out.append((("objective", "weights", name),
                        f"unknown objective term {name!r}" +
                        (f" (did you mean {hint[0]!r}?)" if hint else
                         f" (terms: {', '.join(TERMS)})")))
    if not out and sum(o.weights.values()) <= 0.0:
        out.append((("objective", "weights"), "at least one weight must be positive"))
    return out


def _check_peaks(rcs: PeaksRcsSpec) -> list[tuple[Loc, str]]:
    out = []
    if rcs.width_meaning == "sigma" and rcs.peak_shape != "gaussian":
        out.append((("uav", "rcs", "width_meaning"),
                    "'sigma' applies to the gaussian peak shape only"))
    base_max = rcs.base_rcs_dbsm + sum(abs(c) for c in rcs.base_cos_db + rcs.base_sin_db)
    for i, p in enumerate(rcs.peaks):
        if p.rcs_dbsm <= base_max:
            out.append((("uav", "rcs", "peaks", i, "rcs_dbsm"),
                        f"peak must rise above the base curve (at most {base_max:g} dBsm; "
                        f"got {p.rcs_dbsm:g})"))
    return out
