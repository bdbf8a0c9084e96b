"""Radar sites from a CSV or GeoJSON file beside the scenario (``radar_files:``).

A CSV row or a GeoJSON Point feature's properties carry a radar's fields flattened:
``name``, ``x_km``/``y_km`` (or ``lat_deg``/``lon_deg``; a GeoJSON point's coordinates
give them), ``altitude_m``, ``antenna_height_m``, ``band``, ``pfa`` and the detection
reference ``range_km``, ``rcs_dbsm``, ``pd``; the file's ``defaults`` fill what a row
leaves out.  Each radar is validated as one in ``radars:`` would be, its problems
reported as ``file:row: field: message``.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from radarplan.files import FileProblem, parse_json, read_text
from radarplan.scenario import RadarSpec
from radarplan.text import literal

DETECTION_FIELDS = ("range_km", "rcs_dbsm", "pd")
TEXT_FIELDS = ("name", "band", "role")
MAX_ROWS = 100_000
MAX_SITE_FILE_BYTES = 32 << 20


class SiteProblem(Exception):
    """What is wrong, where: a CSV line, or a GeoJSON feature's number (``feature``)."""

    def __init__(self, line: int | None, field: str, message: str, feature: bool = False):
        self.line, self.field, self.message, self.feature = line, field, message, feature
        super().__init__(message)


def read_sites(path: Path, name: str, defaults: dict) -> list[tuple[int | None, RadarSpec]]:
    """(line or feature number, radar) for every site in the file."""
    try:
        text = read_text(path, MAX_SITE_FILE_BYTES, name)
    except FileProblem as exc:
        raise SiteProblem(None, "", exc.message) from None
    geojson = path.suffix.lower() in (".geojson", ".json")
    rows = _geojson_rows(text, name) if geojson else _csv_rows(text)
    if len(rows) > MAX_ROWS:
        raise SiteProblem(None, "", f"more than {MAX_ROWS} sites")
    return [(line, _radar(values, defaults, line, geojson)) for line, values in rows]


def _csv_rows(text: str) -> list[tuple[int, dict]]:
    try:
        reader = csv.DictReader(text.splitlines())
        header = reader.fieldnames or []
        rows = [(reader.line_num, row) for row in reader]
    except csv.Error as exc:
        raise SiteProblem(None, "", f"not a readable CSV ({exc})") from None
    if "name" not in header:
        raise SiteProblem(1, "", "the header needs a name column")
    out = []
    for line, row in rows:
        if None in row or any(v is None for v in row.values()):
            raise SiteProblem(line, "", "row has a different number of columns than the "
                                        "header")
        values = {}
        for key, raw in row.items():
            raw = raw.strip()
            if raw == "":
                continue
            values[key.strip()] = raw if key.strip() in TEXT_FIELDS else _number(raw)
        out.append((line, values))
    return out


def _number(raw: str):
    try:
        return float(raw)
    except ValueError:
        return raw   # pydantic names the field and says it is not a number


def _geojson_rows(text: str, name: str) -> list[tuple[int, dict]]:
    try:
        data = parse_json(text, name)
    except FileProblem as exc:
        raise SiteProblem(exc.line, "", exc.message) from None
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection" or \
            not isinstance(data.get("features"), list):
        raise SiteProblem(None, "", "not a GeoJSON FeatureCollection")
    out = []
    for k, feature in enumerate(data["features"], start=1):
        geometry = feature.get("geometry") if isinstance(feature, dict) else None
        props = feature.get("properties") if isinstance(feature, dict) else None
        coords = geometry.get("coordinates") if isinstance(geometry, dict) else None
        if not isinstance(geometry, dict) or geometry.get("type") != "Point" or \
                not isinstance(coords, list) or len(coords) not in (2, 3):
            raise SiteProblem(k, "", "needs a Point geometry", feature=True)
        if not all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in coords):
            raise SiteProblem(k, "", "a Point's coordinates must be numbers", feature=True)
        if props is not None and not isinstance(props, dict):
            raise SiteProblem(k, "", "properties must be a mapping of fields", feature=True)
        bad = next((key for key, v in (props or {}).items() if isinstance(v, (dict, list))), None)
        if bad is not None:
            raise SiteProblem(k, literal(bad), "must be a single value", feature=True)
        values = dict(props or {})
        values["lon_deg"], values["lat_deg"] = coords[0], coords[1]
        if len(coords) == 3 and "altitude_m" not in values:
            values["altitude_m"] = coords[2]
        out.append((k, values))
    return out


def _radar(values: dict, defaults: dict, line: int, feature: bool) -> RadarSpec:
    merged = {k: v for k, v in defaults.items() if k != "detection"}
    detection = dict(defaults.get("detection") or {})
    for key, value in values.items():
        if key in DETECTION_FIELDS:
            detection[key] = value
        else:
            merged[key] = value
    merged["detection"] = detection
    try:
        return RadarSpec.model_validate(merged)
    except ValidationError as exc:
        e = exc.errors()[0]
        loc = [str(p) for p in e["loc"] if p != "detection"]
        field = ".".join(loc)
        got = e.get("input")
        what = e["msg"][0].lower() + e["msg"][1:]
        if e["type"] == "missing":
            what = "missing (no column, and no default)"
        elif e["type"] == "extra_forbidden":
            what = "unknown column"
        elif e["type"] in ("float_type", "float_parsing"):
            what = "must be a number"
        elif not isinstance(got, (dict, list)):
            what += f" (got {str(got)[:40]})"
        raise SiteProblem(line, field, what, feature) from None


__all__ = ["SiteProblem", "read_sites"]


# A site whose Pd of the aircraft (above its own false-alarm floor) stays under this
# fraction of p_low everywhere the planner may fly is dropped, as long as all the dropped
# sites together stay under it: then no verdict can change by more than 0.1 % of p_low.
# The same fraction below which the NLP leaves a radar out of its model.
SITE_PRUNE_FRACTION = 1e-3


def reach_excess(scenario, radars) -> np.ndarray:
    """For each radar, the most it could raise its Pd above its Pfa anywhere in the
    planner's flight box and altitude range, at the aircraft's loudest aspect; 0 for a
    radar below the horizon of every point of the box (4/3 Earth).  Terrain only hides
    more, so it is left out: the figure is an upper bound."""
    from radarplan.models.earth import Earth
    from radarplan.models.radar import db_to_linear, snr_for_pd
    from radarplan.models.rcs import loudest_rcs_m2
    from radarplan.scenario import flight_box_m
    from radarplan.world import build_rcs

    x_lo, x_hi, y_lo, y_hi = flight_box_m(scenario)
    u = scenario.uav
    loud = loudest_rcs_m2(build_rcs(scenario))
    x = np.array([r.x_km * 1e3 for r in radars])
    y = np.array([r.y_km * 1e3 for r in radars])
    h = np.array([(r.altitude_m or 0.0) + r.antenna_height_m for r in radars])
    pfa = np.array([r.pfa for r in radars])
    ref_pd = np.array([r.detection.pd for r in radars])
    ref_range = np.array([r.detection.range_km * 1e3 for r in radars])
    ref_rcs = db_to_linear(np.array([r.detection.rcs_dbsm for r in radars]))
    ground = np.hypot(np.maximum.reduce([x_lo - x, np.zeros_like(x), x - x_hi]),
                      np.maximum.reduce([y_lo - y, np.zeros_like(y), y - y_hi]))
    dh = np.maximum.reduce([u.altitude_min_m - h, np.zeros_like(h), h - u.altitude_max_m])
    # The flat slant range is the shortest the sphere allows: an upper bound on Pd.
    r_sq = ground**2 + dh**2 + 1.0
    snr = snr_for_pd(ref_pd, pfa) * ref_range**4 / ref_rcs * loud / (r_sq * r_sq)
    excess = np.exp(np.log(pfa) / (1.0 + snr)) - pfa
    if scenario.world.earth != "flat":
        earth = Earth.sphere(scenario.world.earth_k)
        sight = earth.horizon_m(np.maximum(h, 0.0)) + earth.horizon_m(u.altitude_max_m)
        excess = np.where(ground > sight, 0.0, excess)
    return excess


def prune_sites(scenario, first: int) -> int:
    """Drop the radars from index ``first`` on (those read from site files) that cannot
    reach the flight box, least reaching first (see SITE_PRUNE_FRACTION); returns how
    many were dropped."""
    candidates = scenario.radars[first:]
    if not candidates:
        return 0
    excess = reach_excess(scenario, candidates)
    order = np.argsort(excess, kind="stable")
    budget = SITE_PRUNE_FRACTION * scenario.game.p_low
    dropped = order[np.cumsum(excess[order]) <= budget]
    gone = set(dropped.tolist())
    scenario.radars[first:] = [r for k, r in enumerate(candidates) if k not in gone]
    return len(gone)
