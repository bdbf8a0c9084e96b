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

from pydantic import ValidationError

from radarplan.common.files import FileProblem, parse_json, read_text
from radarplan.common.text import literal
from radarplan.inputs.scenario import RadarSpec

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
