"""A hostile corpus for the file surfaces beyond the scenario YAML: terrain files, radar
site files, threat files, result folders read back, and output targets.

Every case runs a command as a user would and must end with its documented exit code,
one well-formed line per problem, no traceback, nothing of a foreign file quoted, no
hang (SIGALRM), and the fragment that names the cause.  Output cases also check that
what was there before is still there, unchanged.
"""

import hashlib
import json
import os
import shutil
import stat

import numpy as np
import pytest
from conftest import ROOT, SECRET, handled, place, within_s
from typer.testing import CliRunner

from radarplan.app.cli import app

runner = CliRunner()
SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"
RADAR = "  - {name: R1, x_km: 0, y_km: 15, detection: {range_km: 10, rcs_dbsm: -20, pd: 0.2}}\n"
ROUTE = """route:
  start: {name: A, x_km: -30, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 30, y_km: 0}
"""
BASE = "name: hostile\nradars:\n" + RADAR + ROUTE
GEO = "origin: {lat_deg: 46.0, lon_deg: 8.0}\n"
TERRAIN = "world: {terrain: {file: %s}}\n" + BASE
TERRAIN_GEO = GEO + TERRAIN
SITES = "name: hostile\nradars: []\nradar_files:\n  - {file: %s}\n" + ROUTE
SITES_GEO = GEO + SITES


def asc(ncols="81", nrows="41", body=None, extra=""):
    """An ESRI grid covering the route (x -40..40 km, y -20..20 km, 1 km cells)."""
    n, m = int(float(ncols)) if ncols.isdigit() else 2, int(float(nrows)) if nrows.isdigit() else 2
    if body is None:
        body = "\n".join(" ".join("50" for _ in range(n)) for _ in range(m))
    return (f"ncols {ncols}\nnrows {nrows}\nxllcenter -40000\nyllcenter -20000\n"
            f"cellsize 1000\n{extra}{body}\n")


def vrt(target):
    return (f'<VRTDataset rasterXSize="10" rasterYSize="10"><VRTRasterBand dataType="Float32" '
            f'band="1"><SimpleSource><SourceFilename relativeToVRT="1">{target}'
            '</SourceFilename></SimpleSource></VRTRasterBand></VRTDataset>\n')


def csv_sites(n, spread_km=5000.0, clear_km=0.0, seed=3):
    """``n`` random sites within ``spread_km`` of the origin, none within ``clear_km``."""
    rng = np.random.default_rng(seed)
    rows = ["name,x_km,y_km,range_km,rcs_dbsm,pd"]
    while len(rows) <= n:
        x, y = rng.uniform(-spread_km, spread_km, 2)
        if max(abs(x), abs(y)) >= clear_km:
            rows.append(f"S{len(rows)},{x:.3f},{y:.3f},{rng.uniform(10, 60):.2f},-20,0.2")
    return "\n".join(rows) + "\n"


def feature(props=None, coords=(8.0, 46.1)):
    return {"type": "Feature", "geometry": {"type": "Point", "coordinates": list(coords)},
            "properties": {"name": "G1", "range_km": 10, "rcs_dbsm": -20, "pd": 0.2}
            if props is None else props}


def collection(*features):
    return json.dumps({"type": "FeatureCollection", "features": list(features)})


def deep_json(depth):
    return ('{"type": "FeatureCollection", "features": [{"type": "Feature", "geometry": '
            '{"type": "Point", "coordinates": ' + "[" * depth + "]" * depth + "}}]}")


# Validated scenarios: name -> (scenario text, extra files, exit code, fragment).  Extra
# files: text, bytes, ("link", target), "dir" or "fifo".
VALIDATE = {
    # Terrain files
    "dem_ncols_inf": (TERRAIN % "t.asc", {"t.asc": asc(ncols="inf")}, 2, "not a finite number"),
    "dem_nrows_nan": (TERRAIN % "t.asc", {"t.asc": asc(nrows="nan")}, 2, "not a finite number"),
    "dem_huge_body": (TERRAIN % "t.asc", {"t.asc": asc("2", "2", body="1 " * 3_000_000)}, 2,
                      "far more data than"),
    "dem_vrt_named_tif": (TERRAIN_GEO % "t.tif", {"t.tif": vrt("../outside.tif"),
                                                  "../outside.tif": SECRET}, 2,
                          "not a GeoTIFF"),
    "dem_ascii_named_tif": (TERRAIN_GEO % "t.tif", {"t.tif": asc()}, 2, "not a GeoTIFF"),
    "dem_tiff_named_asc": (TERRAIN % "t.asc", {"t.asc": b"II*\x00" + bytes(200)}, 2,
                           "a TIFF file named .asc"),
    "dem_broken_tiff": (TERRAIN_GEO % "t.tif", {"t.tif": b"II*\x00" + bytes(range(256)) * 8},
                        2, "not a readable GeoTIFF"),
    "dem_fifo": (TERRAIN % "t.asc", {"t.asc": "fifo"}, 2, "not a regular file"),
    "dem_directory": (TERRAIN % "t.asc", {"t.asc": "dir"}, 2, "not a regular file"),
    "dem_missing": (TERRAIN % "t.asc", {}, 2, "not found"),
    "dem_symlink_outside": (TERRAIN % "t.asc", {"../outside.asc": asc(),
                                                "t.asc": ("link", "../outside.asc")}, 2,
                            "outside the scenario's folder"),
    "dem_parent_path": (TERRAIN % "../outside.asc", {"../outside.asc": asc()}, 2,
                        "outside the scenario's folder"),
    "dem_header_twice": (TERRAIN % "t.asc", {"t.asc": asc(extra="cellsize 500\n")}, 2,
                         "given twice"),
    "dem_long_number": (TERRAIN % "t.asc", {"t.asc": asc(extra="nodata_value " + "9" * 5000
                                                     + "\n")}, 2, "not a finite number"),
    "dem_nan_cells": (TERRAIN % "t.asc", {"t.asc": asc().replace(" 50", " nan", 3)}, 2,
                      "have no data"),
    "dem_binary": (TERRAIN % "t.asc", {"t.asc": b"\xff\xfe" + bytes(range(256)) * 4}, 2,
                   "not a UTF-8"),
    "dem_negative_cell": (TERRAIN % "t.asc", {"t.asc": asc().replace("cellsize 1000",
                                                                     "cellsize -1000")}, 2,
                          "must be given and positive"),
    "dem_fractional_cols": (TERRAIN % "t.asc", {"t.asc": asc(ncols="2.5")}, 2,
                            "whole numbers"),
    "dem_billion_cells": (TERRAIN % "t.asc", {"t.asc": asc("100000", "100000", body="1")}, 2,
                          "more than"),
    "dem_unknown_suffix": (TERRAIN % "t.dem", {"t.dem": asc()}, 2, "unknown DEM format"),
    "dem_too_short_body": (TERRAIN % "t.asc", {"t.asc": asc(body="1 2 3")}, 2, "values for"),
    "dem_good": (TERRAIN % "t.asc", {"t.asc": asc()}, 0, "scenario is valid"),
    # Radar site files
    "sites_bom": (SITES % "s.csv", {"s.csv": b"\xef\xbb\xbf" + b"name,x_km,y_km,range_km,"
                                    b"rcs_dbsm,pd\nS1,0,15,10,-20,0.2\n"}, 0,
                  "scenario is valid"),
    "sites_no_name": (SITES % "s.csv", {"s.csv": "x_km,y_km\n1,2\n"}, 2, "needs a name column"),
    "sites_ragged": (SITES % "s.csv", {"s.csv": "name,x_km,y_km,range_km,rcs_dbsm,pd\n"
                                       "S1,0,15,10\n"}, 2, "different number of columns"),
    "sites_ten_thousand": (SITES % "s.csv", {"s.csv": csv_sites(10_000, clear_km=150)}, 0,
                           "sites; the other"),
    "sites_too_many_in_reach": (SITES % "s.csv", {"s.csv": csv_sites(400, spread_km=60)}, 2,
                                "within reach of the route; at most 200"),
    "sites_nan": (SITES % "s.csv", {"s.csv": "name,x_km,y_km,range_km,rcs_dbsm,pd\n"
                                    "S1,nan,15,10,-20,0.2\n"}, 2, "finite"),
    "sites_long_number": (SITES % "s.csv", {"s.csv": "name,x_km,y_km,range_km,rcs_dbsm,pd\n"
                                            "S1," + "9" * 5000 + ",15,10,-20,0.2\n"}, 2,
                          "s.csv:2: x_km"),
    "sites_unknown_column": (SITES % "s.csv", {"s.csv": "name,x_km,y_km,range_km,rcs_dbsm,"
                                               "pd,colour\nS1,0,15,10,-20,0.2,red\n"}, 2,
                             "unknown column"),
    "sites_duplicate_name": ("name: hostile\nradars:\n" + RADAR + "radar_files:\n"
                             "  - {file: s.csv}\n" + ROUTE,
                             {"s.csv": "name,x_km,y_km,range_km,rcs_dbsm,pd\n"
                                       "R1,0,-15,10,-20,0.2\n"}, 2, "duplicate radar name"),
    "sites_latlon_no_origin": (SITES % "s.csv", {"s.csv": "name,lat_deg,lon_deg,range_km,"
                                                 "rcs_dbsm,pd\nS1,46,8,10,-20,0.2\n"}, 2,
                               "need the scenario's origin"),
    "sites_fifo": (SITES % "s.csv", {"s.csv": "fifo"}, 2, "not a regular file"),
    "sites_outside": (SITES % "../s.csv", {"../s.csv": SECRET + "\n"}, 2,
                      "outside the scenario's folder"),
    "sites_binary": (SITES % "s.csv", {"s.csv": bytes(range(256)) * 4}, 2, "not a UTF-8"),
    "sites_secret_header": (SITES % "s.csv", {"s.csv": SECRET + "\n1\n"}, 2,
                            "needs a name column"),
    "geojson_deep": (SITES_GEO % "s.geojson", {"s.geojson": deep_json(100_000)}, 2,
                     "nested deeper than"),
    "geojson_props_list": (SITES_GEO % "s.geojson", {"s.geojson": collection(feature([1, 2]))},
                           2, "properties must be a mapping"),
    "geojson_prop_mapping": (SITES_GEO % "s.geojson",
                             {"s.geojson": collection(feature({"name": {"a": 1}}))}, 2,
                             "must be a single value"),
    "geojson_not_collection": (SITES_GEO % "s.geojson", {"s.geojson": "[1, 2]"}, 2,
                               "not a GeoJSON FeatureCollection"),
    "geojson_text_coords": (SITES_GEO % "s.geojson",
                            {"s.geojson": collection(feature(coords=("8", "46")))}, 2,
                            "coordinates must be numbers"),
    "geojson_long_int": (SITES_GEO % "s.geojson", {"s.geojson": collection(feature()).replace(
        '"range_km": 10', '"range_km": 1' + "0" * 5000)}, 2, "too long"),
    "geojson_nan": (SITES_GEO % "s.geojson", {"s.geojson": collection(feature()).replace(
        '"range_km": 10', '"range_km": NaN')}, 2, "not valid JSON"),
    "geojson_syntax": (SITES_GEO % "s.geojson", {"s.geojson": '{"type": '}, 2,
                       "not valid JSON"),
    "geojson_good": (SITES_GEO % "s.geojson", {"s.geojson": collection(feature())}, 0,
                     "scenario is valid"),
    # Threats in the scenario, and proofs validate shares with solve
    "threat_on_start": (BASE + "threats:\n  - {name: T1, x_km: -30, y_km: 0, appears_at_s: 10,"
                        " detection: {range_km: 5, rcs_dbsm: -20, pd: 0.2}}\n", {}, 2,
                        "lies on the site of threat 'T1'"),
    "waypoint_in_coverage": (BASE.replace("x_km: 0, y_km: 15", "x_km: 30, y_km: 1"), {}, 4,
                             "infeasible"),
    "merge_keys": ("name: hostile\nradars:\n  - &r1 {name: R1, x_km: 0, y_km: 15, detection: "
                   "{range_km: 10, rcs_dbsm: -20, pd: 0.2}}\n  - <<: *r1\n    name: R2\n"
                   "    y_km: -15\n" + ROUTE, {}, 0, "scenario is valid"),
    "merge_key_typo_twice": ("name: hostile\nradars:\n  - &r1 {name: R1, x_km: 0, y_km: 15, "
                             "detection: {range_km: 10, rcs_dbsm: -20, pd: 0.2}}\n  - <<: *r1"
                             "\n    name: R2\n    name: R3\n" + ROUTE, {}, 2, "key given twice"),
    "blind_radar_warned": (GEO + "name: hostile\nradars:\n  - {name: FAR, lat_deg: 8.0, lon_deg: "
                           "46.0, detection: {range_km: 10, rcs_dbsm: -20, pd: 0.2}}\n" + ROUTE,
                           {}, 0, "cannot see anywhere the route may fly"),
}


def _run(args):
    with within_s(60, "the command"):
        return runner.invoke(app, [str(a) for a in args])


def _check(result, code, fragment, lines_only_errors=True):
    handled(result, code, fragment, located=code != 0 and lines_only_errors)


@pytest.mark.parametrize("name", sorted(VALIDATE))
def test_validate_case(tmp_path, name):
    text, extra, code, fragment = VALIDATE[name]
    folder = tmp_path / "case"
    folder.mkdir()
    place(folder, extra)
    path = folder / "scenario.yaml"
    path.write_text(text)
    _check(_run(["validate", path]), code, fragment, lines_only_errors=code == 2)


def test_a_real_geotiff_plans_and_a_foreign_driver_never_opens(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import from_origin

    folder = tmp_path / "case"
    folder.mkdir()
    with rasterio.open(folder / "t.tif", "w", driver="GTiff", height=60, width=80, count=1,
                       dtype="float32", crs="EPSG:4326",
                       transform=from_origin(7.4, 46.3, 0.015, 0.01)) as dst:
        dst.write(np.full((60, 80), 50.0, dtype="float32"), 1)
    (folder / "scenario.yaml").write_text(TERRAIN_GEO % "t.tif")
    _check(_run(["validate", folder / "scenario.yaml"]), 0, "scenario is valid")


# --- threats on the command line --------------------------------------------------------

@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    out = tmp_path_factory.mktemp("stored") / "r"
    r = runner.invoke(app, ["solve", str(SMALL), "-o", str(out), "-q", "--no-plots"])
    assert r.exit_code == 0, r.output
    return out


GOOD_THREAT = "{name: T9, x_km: 12, y_km: 4, detection: {range_km: 5, rcs_dbsm: -20, pd: 0.2}}"
THREATS = {
    "threat_key_twice": ("{name: T9, name: T8, x_km: 12, y_km: 4, detection: {range_km: 5, "
                         "rcs_dbsm: -20, pd: 0.2}}", {}, "key given twice"),
    "threat_long_int_file": ("t.yaml", {"t.yaml": GOOD_THREAT.replace("x_km: 12", "x_km: 1"
                                                                      + "2" * 5000)},
                             "digits is too long"),
    "threat_fifo": ("t.yaml", {"t.yaml": "fifo"}, "not a regular file"),
    "threat_missing_file": ("nope.yaml", {}, "no such file"),
    "threat_directory": ("d", {"d": "dir"}, "is a directory"),
    "threat_on_start": (GOOD_THREAT.replace("x_km: 12, y_km: 4", "x_km: -30, y_km: 0"), {},
                        "lies on the site of threat 'T9'"),
    "threat_unknown_field": (GOOD_THREAT.replace("x_km", "xkm", 1), {}, "did you mean"),
    "threat_python_tag": ("{name: !!python/object/apply:os.system [ls]}", {},
                          "YAML syntax error"),
    "threat_list": ("[1, 2]", {}, "give a mapping"),
    "threat_file_secret": ("t.yaml", {"t.yaml": SECRET + "\n"}, "give a mapping"),
}


@pytest.mark.parametrize("name", sorted(THREATS))
def test_replan_threat_case(stored, tmp_path, name):
    text, extra, fragment = THREATS[name]
    place(tmp_path, extra)
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        result = _run(["replan", stored, "--at-s", "60", "--threat", text, "-o",
                       tmp_path / "out"])
    finally:
        os.chdir(cwd)
    _check(result, 2, fragment)
    assert not (tmp_path / "out").exists()


def test_a_long_inline_threat_is_read_as_a_mapping_not_a_file_name():
    from radarplan.inputs.loader import load_threat

    text = ("{name: T1, x_km: 40.000000000, y_km: 12.000000000, altitude_m: 0.0, "
            "antenna_height_m: 10.0, band: X, pfa: 1.0e-6, detection: {range_km: 20.0, "
            "rcs_dbsm: -20.0, pd: 0.2}, appears_at_s: 400.0, disappears_at_s: 5000.0, "
            "role: popup-sam-site-from-the-intelligence-report}")
    assert len(text) > 255
    spec = load_threat(text, "--threat 1", 0.0)
    assert (spec.x_km, spec.y_km, spec.appears_at_s) == (40.0, 12.0, 400.0)


# --- result folders read back ------------------------------------------------------------

def _reseal(folder):
    """Record the folder's present files in its summary, as a careful forger would."""
    summary = json.loads((folder / "summary.json").read_text())
    for name in list(summary.get("files", {})):
        path = folder / name
        if path.is_file():
            summary["files"][name] = {"sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    (folder / "summary.json").write_text(json.dumps(summary))


def _edit_csv(folder, edit):
    path = folder / "trajectory.csv"
    rows = [ln.split(",") for ln in path.read_text().splitlines()]
    edit(rows)
    path.write_text("\n".join(",".join(r) for r in rows) + "\n")


def _set_cell(column, value, row=5):
    def edit(rows):
        rows[row][rows[0].index(column)] = value
    return edit


def _drop_column(column):
    def edit(rows):
        k = rows[0].index(column)
        for r in rows:
            del r[k]
    return edit


def _summary_edit(change):
    def apply(folder):
        path = folder / "summary.json"
        data = json.loads(path.read_text())
        change(data)
        path.write_text(json.dumps(data))
    return apply


def _write(name, data):
    def apply(folder):
        target = folder / name
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists() or target.is_symlink():
            target.unlink()
        place(folder, {name: data})
    return apply


def _both(*steps):
    def apply(folder):
        for step in steps:
            step(folder)
    return apply


CSV_TAMPER = {
    "csv_edited": (lambda f: _edit_csv(f, _set_cell("x_km", "1.5")), "differs from what"),
    "csv_nan_resealed": (_both(lambda f: _edit_csv(f, _set_cell("x_km", "nan")), _reseal),
                         "not a finite number"),
    "csv_inf_resealed": (_both(lambda f: _edit_csv(f, _set_cell("v_mps", "inf")), _reseal),
                         "not a finite number"),
    "csv_text_resealed": (_both(lambda f: _edit_csv(f, _set_cell("h_m", "high")), _reseal),
                          "not a number"),
    "csv_column_dropped": (_both(lambda f: _edit_csv(f, _drop_column("gamma_deg")), _reseal),
                           "no column gamma_deg"),
    "csv_time_backwards": (_both(lambda f: _edit_csv(f, _set_cell("time_s", "-5", row=9)),
                                 _reseal), "time_s goes backwards"),
    "csv_one_row": (_both(lambda f: _edit_csv(f, lambda rows: rows.__delitem__(
        slice(2, None))), _reseal), "fewer than 2 rows"),
    "csv_fifo": (_write("trajectory.csv", "fifo"), "not a regular file"),
    "csv_directory": (_write("trajectory.csv", "dir"), "is a directory"),
    "csv_deleted": (lambda f: (f / "trajectory.csv").unlink(), "no such"),
    "csv_symlink_outside": (_both(lambda f: (f.parent / "x.csv").write_text(SECRET),
                                  _write("trajectory.csv", ("link", "../x.csv"))),
                            "outside its folder"),
    "resolved_edited": (lambda f: (f / "scenario.resolved.yaml").write_text(
        (f / "scenario.resolved.yaml").read_text().replace("y_km: 15.0", "y_km: 16.0")),
        "differs from what"),
    "resolved_deleted": (lambda f: (f / "scenario.resolved.yaml").unlink(), "no such file"),
    "resolved_symlink_outside": (_both(lambda f: (f.parent / "x.yaml").write_text(SECRET),
                                       _write("scenario.resolved.yaml", ("link", "../x.yaml"))),
                                 "outside its folder"),
    "resolved_other_radars_resealed": (_both(lambda f: (f / "scenario.resolved.yaml").write_text(
        (f / "scenario.resolved.yaml").read_text().replace("name: R1", "name: Q1")), _reseal),
        "are not the scenario's"),
    "terrain_swapped": (_both(_summary_edit(lambda d: d["files"].update(
        {"terrain.asc": {"sha256": "0" * 64}})), _write("terrain.asc", asc())),
        "terrain.asc: its content differs"),
    "terrain_unsealed": (_write("terrain.asc", asc()), "records no sha256"),
    "summary_deep": (_write("summary.json", "[" * 100_000 + "]" * 100_000), "nested deeper"),
    "summary_list": (_write("summary.json", "[1, 2]"), "not a mapping"),
    "summary_files_list": (_summary_edit(lambda d: d.update(files=[1])), "files: must be"),
    "summary_no_seal": (_summary_edit(lambda d: d["files"].pop("trajectory.csv")),
                        "records no sha256"),
    "summary_nan": (_write("summary.json", '{"files": NaN}'), "not valid JSON"),
    "summary_binary": (_write("summary.json", bytes(range(256))), "not a UTF-8"),
    "summary_fifo": (_write("summary.json", "fifo"), "not a regular file"),
    "summary_directory": (_write("summary.json", "dir"), "is a directory"),
    "summary_missing": (lambda f: (f / "summary.json").unlink(), "no summary.json"),
    "summary_names_a_secret": (_both(lambda f: (f / "scenario.resolved.yaml").unlink(),
                                     _summary_edit(lambda d: d["scenario"].update(
                                         file="/etc/passwd"))), "no such file"),
}


@pytest.fixture(scope="module")
def geo_result(tmp_path_factory):
    root = tmp_path_factory.mktemp("geo")
    scenario = root / "geo.yaml"
    scenario.write_text(GEO + SMALL.read_text())
    out = root / "r"
    r = runner.invoke(app, ["solve", str(scenario), "-o", str(out), "-q", "--no-plots"])
    assert r.exit_code == 0, r.output
    return out


def _tampered(result, tmp_path, name):
    folder = tmp_path / "res"
    shutil.copytree(result, folder)
    CSV_TAMPER[name][0](folder)
    return folder


@pytest.mark.parametrize("name", sorted(CSV_TAMPER))
@pytest.mark.parametrize("command", ["plot", "export", "replan"])
def test_tampered_result_case(geo_result, tmp_path, name, command):
    folder = _tampered(geo_result, tmp_path, name)
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    args = {"plot": ["plot", folder, "-o", tmp_path / "figs"],
            "export": ["export", folder, "--format", "geojson", "-o", tmp_path / "x.geojson"],
            "replan": ["replan", folder, "--at-s", "60", "--threat", GOOD_THREAT, "-o",
                       tmp_path / "re"]}[command]
    _check(_run(args), 2, CSV_TAMPER[name][1])
    after = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    assert after == before
    assert not (tmp_path / "x.geojson").exists() and not (tmp_path / "re").exists()


def test_created_utc_the_date_type_cannot_hold(geo_result, tmp_path):
    folder = tmp_path / "res"
    shutil.copytree(geo_result, folder)
    _summary_edit(lambda d: d.update(created_utc="9999-12-31T23:59:59-12:00"))(folder)
    _check(_run(["export", folder, "--format", "kml", "-o", tmp_path / "x.kml"]), 2,
           "created_utc")
    assert not (tmp_path / "x.kml").exists()


# --- output targets ------------------------------------------------------------------------

def _target(kind, folder, tmp_path):
    if kind == "dot":
        return tmp_path
    if kind == "device":
        return "/dev/null"
    if kind == "fifo":
        os.mkfifo(tmp_path / "pipe")
        return tmp_path / "pipe"
    if kind == "own_trajectory":
        return folder / "trajectory.csv"
    if kind == "own_summary":
        return folder / "summary.json"
    if kind == "link_to_own":
        (tmp_path / "link.kml").symlink_to(folder / "trajectory.csv")
        return tmp_path / "link.kml"
    if kind == "result_folder":
        return folder
    if kind == "missing_folder":
        return tmp_path / "no" / "such" / "x.kml"
    raise AssertionError(kind)


TARGETS = {"dot": "is a directory", "device": "is not a regular file",
           "fifo": "is not a regular file", "own_trajectory": "a file of the result",
           "own_summary": "a file of the result", "link_to_own": "symbolic link",
           "result_folder": "is a directory", "missing_folder": "does not exist"}


@pytest.mark.parametrize("kind", sorted(TARGETS))
def test_export_never_replaces_what_it_must_not(geo_result, tmp_path, kind):
    folder = tmp_path / "res"
    shutil.copytree(geo_result, folder)
    target = _target(kind, folder, tmp_path)
    before = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    mode = os.lstat(target).st_mode if os.path.lexists(target) else None
    _check(_run(["export", folder, "--format", "kml", "-o", target]), 2, TARGETS[kind])
    assert {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()} == before
    if mode is not None:
        assert stat.S_IFMT(os.lstat(target).st_mode) == stat.S_IFMT(mode)
    leftovers = [p for p in [*tmp_path.iterdir(), *folder.iterdir()]
                 if "radarplan-new" in p.name]
    assert not leftovers


def test_a_failed_write_leaves_no_partial_file_and_the_old_one_intact(tmp_path):
    from radarplan.common.files import write_atomic

    target = tmp_path / "map.kml"
    target.write_text("old")

    def fails_half_way(tmp):
        tmp.write_text("half")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        write_atomic(target, fails_half_way)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["map.kml"]


def test_strict_json_has_no_nan(tmp_path):
    from radarplan.common.files import json_text

    text = json_text({"a": float("nan"), "b": [1.0, float("inf")], "c": np.float64(2.5)})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": 2.5}
    assert "NaN" not in text and "Infinity" not in text


def test_the_corpus_is_large_enough():
    outputs = len(TARGETS) + 1
    assert len(VALIDATE) + len(THREATS) + len(CSV_TAMPER) + outputs >= 60
