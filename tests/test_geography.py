"""Radar horizon, terrain masking, geographic scenarios and map exports.

Expected values come from outside the code: the 4/3-Earth horizon rule of thumb, the
law of cosines on a sphere, a line of sight marched by the test itself in 3-D on the
sphere, pyproj's geodesic (not its projection), and the exports read back by the
standard library's XML and JSON parsers.
"""

import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import SCENARIOS, read_columns, solved
from scipy.interpolate import RegularGridInterpolator
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.inputs.loader import ScenarioError, load_scenario
from radarplan.physics.models.earth import EARTH_RADIUS_M, Earth, visibility_factor
from radarplan.physics.world import build_world

runner = CliRunner()
RIDGE = SCENARIOS / "terrain" / "ridge.yaml"
K_R = 4.0 / 3.0 * EARTH_RADIUS_M


def _scenario(tmp_path, body: str, name: str = "s.yaml"):
    path = tmp_path / name
    path.write_text(body)
    return path


BASE = """
name: geo
radars:
  - {{name: R1, x_km: 0, y_km: 0, altitude_m: 0, antenna_height_m: {h1},
     detection: {{range_km: 400, rcs_dbsm: -20, pd: 0.5}}}}
route:
  start: {{name: A, x_km: -300, y_km: 50, altitude_m: 1000}}
  end: {{name: B, x_km: 300, y_km: 50}}
{extra}
"""


def _horizon_km(h1: float, h2: float) -> float:
    return 4.12 * (math.sqrt(h1) + math.sqrt(h2))


@pytest.mark.parametrize("h1, h2", [(10.0, 1000.0), (30.0, 300.0), (100.0, 5000.0)])
def test_horizon_range_is_the_four_thirds_earth_rule(tmp_path, h1, h2):
    world = build_world(load_scenario(_scenario(tmp_path, BASE.format(h1=h1, extra=""))))
    ranges = np.linspace(1e3, 600e3, 600_001)
    x = np.zeros((6, ranges.size))
    x[0], x[2] = ranges, h2
    seen = world.visible(x)[0]
    last = ranges[np.flatnonzero(seen)[-1]] / 1e3
    # 4.12 km is the rule's rounded constant (sqrt(2 k R_e) = 4.122 km/sqrt(m)).
    assert last == pytest.approx(_horizon_km(h1, h2), rel=2e-3)
    assert not seen[ranges / 1e3 > 1.002 * _horizon_km(h1, h2)].any()


def test_flat_earth_has_no_horizon(tmp_path):
    world = build_world(load_scenario(_scenario(
        tmp_path, BASE.format(h1=0.0, extra="world: {earth: flat}"))))
    x = np.zeros((6, 1))
    x[0], x[2] = 500e3, 10.0
    assert world.visible(x)[0, 0]


def test_slant_range_on_the_sphere_is_the_law_of_cosines():
    earth = Earth.sphere()
    for d, h1, h2 in [(1e3, 10.0, 100.0), (80e3, 15.0, 3000.0), (400e3, 0.0, 12000.0),
                      (1000e3, 50.0, 20000.0)]:
        r1, r2 = K_R + h1, K_R + h2
        # r1^2 + r2^2 - 2 r1 r2 cos(theta), written without its cancellation in doubles.
        exact = (r2 - r1) ** 2 + 4 * r1 * r2 * math.sin(d / (2 * K_R)) ** 2
        assert earth.slant_range_sq(d * d, h1, h2) == pytest.approx(exact, rel=1e-9)


def test_smooth_visibility_errs_towards_seeing():
    clearance = np.linspace(-1000.0, 1000.0, 20001)
    v = visibility_factor(clearance)
    assert v[clearance >= 0].min() > 0.99        # seen by the exact mask: NLP sees too
    assert v[clearance < -300].max() < 0.01      # far below the floor: hidden in both
    assert np.all(np.diff(v) >= 0)


# A wall 1200 m high along y = 20 km, a radar at the origin: the test's own world.
WALL_ASC_HEADER = "ncols {nx}\nnrows {ny}\nxllcenter {x0}\nyllcenter {y0}\ncellsize {c}\n"


def _wall(x, y):
    return 1200.0 * np.exp(-0.5 * ((y - 20e3) / 1500.0) ** 2)


def _write_grid(path, fn, x0=-40e3, y0=-20e3, nx=161, ny=141, cell=500.0, holes=False):
    xs = x0 + cell * np.arange(nx)
    ys = y0 + cell * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    z = fn(gx, gy)
    if holes:
        z[nx // 2, ny // 2] = np.nan
    rows = [" ".join(f"{v:.3f}" for v in z[:, j]) for j in range(ny - 1, -1, -1)]
    path.write_text(WALL_ASC_HEADER.format(nx=nx, ny=ny, x0=x0, y0=y0, c=cell) +
                    "\n".join(rows) + "\n")
    return RegularGridInterpolator((xs, ys), z)


WALL_SCENARIO = """
name: wall
world: {{earth: sphere, terrain: {{file: wall.asc}}}}
radars:
  - {{name: R1, x_km: 0, y_km: 0, antenna_height_m: 10,
     detection: {{range_km: 60, rcs_dbsm: -20, pd: 0.2}}}}
route:
  start: {{name: A, x_km: -30, y_km: 35, altitude_m: 500}}
  end: {{name: B, x_km: 30, y_km: 35}}
{extra}
"""


def _sphere_los_clear(ground, radar, target, steps=4000):
    """The test's own line of sight: both ends as 3-D points on the 4/3-Earth sphere
    (local x, y as ground distance along their bearing from the radar), the chord
    between them sampled, each sample's height above the sphere against the terrain."""
    def point(x, y, h):
        d, bearing = math.hypot(x - radar[0], y - radar[1]), math.atan2(y - radar[1],
                                                                         x - radar[0])
        theta = d / K_R
        r = K_R + h
        return np.array([r * math.sin(theta) * math.cos(bearing),
                         r * math.sin(theta) * math.sin(bearing), r * math.cos(theta)])
    a, b = point(*radar), point(*target)
    f = np.linspace(0.0, 1.0, steps)[1:-1, None]
    p = a + f * (b - a)
    r = np.linalg.norm(p, axis=1)
    theta = np.arccos(np.clip(p[:, 2] / r, -1, 1))
    bearing = np.arctan2(p[:, 1], p[:, 0])
    gx = radar[0] + K_R * theta * np.cos(bearing)
    gy = radar[1] + K_R * theta * np.sin(bearing)
    return bool(np.all(r - K_R >= ground(np.column_stack([gx, gy]))))


def test_a_ridge_hides_what_lies_behind_it(tmp_path):
    ground = _write_grid(tmp_path / "wall.asc", _wall)
    s = load_scenario(_scenario(tmp_path, WALL_SCENARIO.format(extra="")))
    world = build_world(s)
    radar = (0.0, 0.0, float(ground([[0.0, 0.0]])[0]) + 10.0)
    assert world.radars[0].h_m == pytest.approx(radar[2])   # the site sits on the DEM
    rng = np.random.default_rng(7)
    xs, ys = rng.uniform(-30e3, 30e3, 60), rng.uniform(22e3, 45e3, 60)
    hs = rng.uniform(100.0, 4000.0, 60)
    x = np.zeros((6, xs.size))
    x[0], x[1], x[2], x[3] = xs, ys, hs, 200.0
    pd = world.detect(x).pd_network
    hidden = 0
    for k in range(xs.size):
        clear = _sphere_los_clear(ground, radar, (xs[k], ys[k], hs[k]))
        floor = world._floor_m(0, xs[k:k + 1], ys[k:k + 1])[0]
        if abs(hs[k] - floor) < 30.0:
            continue  # within a few metres of the shadow's edge: sampling decides
        if clear:
            assert pd[k] > 0.0, (xs[k], ys[k], hs[k])
        else:
            hidden += 1
            assert pd[k] == 0.0, (xs[k], ys[k], hs[k])
    assert hidden >= 10   # the draw does test the shadow


def test_bad_dems_get_one_line_naming_the_file(tmp_path):
    def error(extra="", dem=None, holes=False, **grid):
        if dem is not None:
            _write_grid(tmp_path / dem, _wall, holes=holes, **grid)
        path = _scenario(tmp_path, WALL_SCENARIO.format(extra=extra))
        with pytest.raises(ScenarioError) as exc:
            load_scenario(path)
        assert len(exc.value.problems) == 1
        return str(exc.value)

    (tmp_path / "wall.asc").unlink(missing_ok=True)
    assert "wall.asc" in error() and "not found" in error()
    text = error(dem="wall.asc", holes=True)
    assert "wall.asc" in text and "no data" in text
    text = error(dem="wall.asc", x0=0.0)        # starts east of A
    assert "wall.asc: does not cover route point 'A'" in text
    assert ":3:" in text                         # the world.terrain line
    (tmp_path / "wall.asc").write_text("ncols 3\nnrows 2\ncellsize 1\nxllcorner 0\n1 2 3\n")
    assert "yllcorner" in error()


def test_geotiff_dems_need_a_crs_and_the_origin(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import from_origin

    def tif(name, crs):
        with rasterio.open(tmp_path / name, "w", driver="GTiff", height=50, width=60,
                           count=1, dtype="float32", crs=crs,
                           transform=from_origin(7.4, 46.6, 0.02, 0.02)) as dst:
            dst.write(np.full((50, 60), 300.0, dtype="float32"), 1)

    tif("nocrs.tif", None)
    tif("wgs.tif", "EPSG:4326")
    body = WALL_SCENARIO.replace("wall.asc", "{dem}")
    for dem, origin, fragment in [("nocrs.tif", True, "has no CRS"),
                                  ("wgs.tif", False, "needs the scenario's origin")]:
        extra = "origin: {lat_deg: 46.0, lon_deg: 8.0}" if origin else ""
        path = _scenario(tmp_path, body.format(dem=dem, extra=extra))
        with pytest.raises(ScenarioError) as exc:
            load_scenario(path)
        assert dem in str(exc.value) and fragment in str(exc.value)
    s = load_scenario(_scenario(tmp_path, body.format(
        dem="wgs.tif", extra="origin: {lat_deg: 46.0, lon_deg: 8.0}")))
    dem = s.world.terrain.grid
    assert dem.ground(0.0, 0.0) == pytest.approx(300.0, abs=1e-3)
    # 46.6 N to 45.6 N, 7.4 E to 8.6 E: about 111 km north-south, 93 km east-west.
    x_lo, x_hi, y_lo, y_hi = dem.extent
    assert 80e3 < x_hi - x_lo < 95e3 and 100e3 < y_hi - y_lo < 112e3


GEO = """
name: geo
origin: {lat_deg: 46.0, lon_deg: 8.0}
radars:
  - {name: R1, lat_deg: 45.7, lon_deg: 8.1, detection: {range_km: 60, rcs_dbsm: -20, pd: 0.2}}
route:
  start: {name: A, lat_deg: 46.1, lon_deg: 7.3, altitude_m: 800}
  waypoints: [{name: W, x_km: 10, y_km: 20}]
  end: {name: B, lat_deg: 46.2, lon_deg: 8.9}
"""


def test_lat_lon_places_round_trip_and_keep_geodesic_distances(tmp_path):
    from radarplan.inputs.geodesy import LocalFrame, geodesic_m

    s = load_scenario(_scenario(tmp_path, GEO))
    frame = LocalFrame(46.0, 8.0)
    a, b = s.route.start, s.route.end
    lat, lon = frame.to_geodetic(np.array([a.x_km, b.x_km]) * 1e3,
                                 np.array([a.y_km, b.y_km]) * 1e3)
    # 1 cm is 9e-8 deg of latitude.
    assert lat[0] == pytest.approx(46.1, abs=9e-8) and lon[0] == pytest.approx(7.3, abs=1.3e-7)
    assert lat[1] == pytest.approx(46.2, abs=9e-8) and lon[1] == pytest.approx(8.9, abs=1.3e-7)
    local = math.hypot(b.x_km - a.x_km, b.y_km - a.y_km) * 1e3
    assert local == pytest.approx(geodesic_m(46.1, 7.3, 46.2, 8.9), rel=1e-4)
    # From the origin the frame is exact.
    assert math.hypot(a.x_km, a.y_km) * 1e3 == pytest.approx(geodesic_m(46.0, 8.0, 46.1, 7.3),
                                                             abs=1e-3)


@pytest.mark.parametrize("radar, fragment", [
    ("{name: R1, x_km: 1, y_km: 2, lat_deg: 45.7, lon_deg: 8.1}", "not both"),
    ("{name: R1}", "needs a place"),
    ("{name: R1, lat_deg: 45.7}", "lat_deg and lon_deg go together"),
])
def test_places_given_both_ways_or_neither_are_located_errors(tmp_path, radar, fragment):
    body = GEO.replace("{name: R1, lat_deg: 45.7, lon_deg: 8.1, ", radar[:-1] + ", ")
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_scenario(tmp_path, body))
    text = str(exc.value)
    assert fragment in text and "s.yaml:5:" in text and "radars[0]" in text


def test_lat_lon_without_an_origin_is_an_error(tmp_path):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_scenario(tmp_path, GEO.replace("origin: {lat_deg: 46.0, lon_deg: 8.0}",
                                                      "")))
    assert "need the scenario's origin" in str(exc.value)


@pytest.fixture(scope="module")
def ridge_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("ridge") / "out"
    return solved(RIDGE, out)


def test_the_ridge_plan_flies_in_its_shadow(ridge_result, tmp_path):
    tr = read_columns(ridge_result / "trajectory.csv")
    text = (SCENARIOS / "terrain" / "ridge.asc").read_text().split("\n")
    head = dict(line.split() for line in text[:6])
    nx, ny, c = int(head["ncols"]), int(head["nrows"]), float(head["cellsize"])
    z = np.array([[float(v) for v in line.split()] for line in text[6:] if line.strip()])
    xs = float(head["xllcenter"]) + c * np.arange(nx)
    ys = float(head["yllcenter"]) + c * np.arange(ny)
    ground = RegularGridInterpolator((xs, ys), z[::-1].T)
    x, y, h = tr["x_km"] * 1e3, tr["y_km"] * 1e3, tr["h_m"]
    assert np.allclose(tr["agl_m"], h - ground(np.column_stack([x, y])), atol=0.01)
    assert tr["agl_m"].min() >= 0.9 * 100.0                       # uav.min_agl_m
    radar = (0.0, -45e3, float(ground([[0.0, -45e3]])[0]) + 15.0)
    for k in range(0, x.size, 200):
        assert not _sphere_los_clear(ground, radar, (x[k], y[k], h[k]), steps=2000)
        assert tr["pd_network"][k] == 0.0
    # Without the ridge the radar sees the straight line: the plan must detour.
    flat = _scenario(tmp_path, RIDGE.read_text().replace("  terrain: {file: ridge.asc}\n", ""))
    out = tmp_path / "flat"
    solved(flat, out)
    bare = read_columns(out / "trajectory.csv")
    assert tr["distance_km"][-1] < 0.9 * bare["distance_km"][-1]
    assert tr["pd_network"].mean() < bare["pd_network"].mean()
    assert tr["distance_km"][-1] == pytest.approx(120.0, rel=0.01)   # the straight line A-B


def test_ridge_exports_parse_back(ridge_result, tmp_path):
    tr = read_columns(ridge_result / "trajectory.csv")
    n = tr["time_s"].size
    files = {}
    for fmt in ("kml", "geojson", "czml"):
        files[fmt] = tmp_path / f"ridge.{fmt}"
        r = runner.invoke(app, ["export", str(ridge_result), "--format", fmt, "-o",
                                str(files[fmt]), "--start-utc", "2026-06-01T12:00:00Z"])
        assert r.exit_code == 0, r.output
    ns = {"k": "http://www.opengis.net/kml/2.2", "gx": "http://www.google.com/kml/ext/2.2"}
    root = ET.parse(files["kml"]).getroot()
    track = root.find(".//gx:Track", ns)
    whens = track.findall("k:when", ns)
    coords = track.findall("gx:coord", ns)
    assert len(whens) == len(coords) == n
    assert whens[0].text.startswith("2026-06-01T12:00:00")
    lon, lat, alt = map(float, coords[-1].text.split())
    assert (lat, lon) == pytest.approx((tr["lat_deg"][-1], tr["lon_deg"][-1]), abs=1e-7)
    assert alt == pytest.approx(tr["h_m"][-1], abs=0.01)
    assert root.findall(".//k:Polygon", ns)          # coverage drawn
    # Every placemark named; each exposure line has the time span it is flown in.
    assert all(p.find("k:name", ns) is not None and p.find("k:name", ns).text
               for p in root.iter(f"{{{ns['k']}}}Placemark"))

    gj = json.loads(files["geojson"].read_text())
    flight = next(f for f in gj["features"] if f["properties"]["kind"] == "flight")
    assert len(flight["geometry"]["coordinates"]) == n
    assert gj["times_s"] == pytest.approx(list(tr["time_s"]), abs=1e-3)
    assert "time_s" not in flight["properties"]
    assert flight["properties"]["duration_s"] == pytest.approx(
        tr["time_s"][-1] - tr["time_s"][0], abs=1e-3)
    # Coordinates at 1e-7 degrees: no more digits than that anywhere in the file.
    digits = [len(str(v).split(".")[1]) for f in gj["features"]
              for v in np.ravel(f["geometry"]["coordinates"]) if "." in str(v)]
    assert max(digits) <= 7
    lon, lat, _ = flight["geometry"]["coordinates"][-1]
    assert (lat, lon) == pytest.approx((tr["lat_deg"][-1], tr["lon_deg"][-1]), abs=1e-7)
    assert {f["properties"]["kind"] for f in gj["features"]} >= {"route_point", "radar",
                                                                  "coverage"}
    assert {f["properties"].get("radar") for f in gj["features"]
            if f["properties"]["kind"] == "coverage"} == {"SR1"}
    cz = json.loads(files["czml"].read_text())
    packet = next(p for p in cz if p["id"] == "flight")
    samples = packet["position"]["cartographicDegrees"]
    assert len(samples) == 4 * n
    assert samples[-4] == pytest.approx(tr["time_s"][-1] - tr["time_s"][0])
    assert packet["availability"].startswith("2026-06-01T12:00:00")


def _to_segments(px, py, x, y):
    """Each point's distance to the polyline through (px, py)."""
    best = np.full(x.size, np.inf)
    for (ax, ay, bx, by) in zip(px[:-1], py[:-1], px[1:], py[1:], strict=True):
        dx, dy = bx - ax, by - ay
        s = np.clip(((x - ax) * dx + (y - ay) * dy) / max(dx * dx + dy * dy, 1e-12), 0, 1)
        best = np.minimum(best, np.hypot(ax + s * dx - x, ay + s * dy - y))
    return best


def test_mission_files_fly_the_planned_track_within_their_tolerance(ridge_result, tmp_path):
    import gpxpy
    from pymavlink import mavwp

    tr = read_columns(ridge_result / "trajectory.csv")
    scenario = load_scenario(RIDGE)
    files = {}
    for fmt in ("qgc-plan", "mavlink", "gpx"):
        files[fmt] = tmp_path / f"ridge.{fmt}"
        r = runner.invoke(app, ["export", str(ridge_result), "--format", fmt, "-o",
                                str(files[fmt]), "--cross-track-m", "150", "--vertical-m",
                                "40", "--start-utc", "2026-06-01T12:00:00Z"])
        assert r.exit_code == 0, r.output
    # GPX, read by gpxpy: the route's waypoints, the whole track with its times.
    gpx = gpxpy.parse(files["gpx"].read_text())
    route = gpx.routes[0].points
    lat = np.array([p.latitude for p in route])
    lon = np.array([p.longitude for p in route])
    alt = np.array([p.elevation for p in route])
    assert 2 < len(route) < tr["time_s"].size / 20     # reduced, and not to a line
    assert [route[0].name, route[-1].name] == [p.name for p in (scenario.route.start,
                                                                 scenario.route.end)]
    track = gpx.tracks[0].segments[0].points
    assert len(track) == tr["time_s"].size
    assert (track[-1].time - track[0].time).total_seconds() == pytest.approx(
        tr["time_s"][-1] - tr["time_s"][0], abs=1e-3)
    # Every planned sample lies within the tolerance of the legs between waypoints
    # (1e-7 degrees of rounding, about 1 cm), sideways and in height.
    px, py = scenario.origin.frame().to_local(lat, lon)
    x, y = tr["x_km"] * 1e3, tr["y_km"] * 1e3
    assert _to_segments(px, py, x, y).max() <= 150.0 + 0.1
    t_wp = np.array([(p.time - track[0].time).total_seconds() for p in route])
    assert np.all(np.diff(t_wp) > 0)
    assert np.abs(np.interp(tr["time_s"], t_wp, alt) - tr["h_m"]).max() < 2 * 40.0
    # QGroundControl's plan: the same waypoints, in its global (AMSL) frame, and each
    # commanded airspeed within the aircraft's speed range.
    plan = json.loads(files["qgc-plan"].read_text())
    assert (plan["fileType"], plan["version"], plan["mission"]["version"]) == ("Plan", 1, 2)
    items = plan["mission"]["items"]
    waypoints = [i["params"][4:7] for i in items if i["command"] == 16]
    assert np.allclose(waypoints, np.column_stack([lat, lon, alt])[1:], rtol=0, atol=1e-9)
    assert all(i["frame"] == 0 for i in items if i["command"] == 16)
    assert [i["doJumpId"] for i in items] == list(range(1, len(items) + 1))
    speeds = [i["params"][1] for i in items if i["command"] == 178]
    uav = scenario.uav
    assert speeds and all(uav.speed_min_mps <= v <= uav.speed_max_mps for v in speeds)
    assert plan["mission"]["plannedHomePosition"] == pytest.approx([lat[0], lon[0], alt[0]])
    # The MAVLink waypoint list, read by pymavlink: home, then the plan's items.
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(files["mavlink"])) == len(items) + 1
    nav = [loader.wp(k) for k in range(1, loader.count()) if loader.wp(k).command == 16]
    assert np.allclose([(w.x, w.y, w.z) for w in nav], waypoints, rtol=0, atol=1e-6)


def test_exported_coverage_is_the_radar_equations_disc(tmp_path):
    # Flat Earth, one radar whose reference point is Pd = p_low at -20 dBsm (the paper
    # RCS's quietest level, its peaks' skirts adding under 0.01 dB): at altitude h its
    # coverage is the disc of radius sqrt(R0^2 - (h - h_radar)^2).
    from radarplan.inputs.geodesy import geodesic_m

    small = SCENARIOS.parent / "tests" / "data" / "small_crossing.yaml"
    out = tmp_path / "out"
    solved(small, out, "--set", "origin={lat_deg: 46.0, lon_deg: 8.0}",
           "--set", "world.earth=flat")
    path = tmp_path / "c.geojson"
    r = runner.invoke(app, ["export", str(out), "--format", "geojson", "-o", str(path),
                            "--altitudes-m", "1000,6000"])
    assert r.exit_code == 0, r.output
    features = json.loads(path.read_text())["features"]
    site = next(f for f in features if f["properties"]["kind"] == "radar")
    lon0, lat0, h0 = site["geometry"]["coordinates"]
    assert h0 == pytest.approx(10.0)     # the default antenna on a sea-level site
    for alt in (1000.0, 6000.0):
        rings = [f["geometry"]["coordinates"][0] for f in features
                 if f["properties"]["kind"] == "coverage" and f["properties"]["altitude_m"] == alt]
        assert len(rings) == 1 and rings[0][0] == rings[0][-1]
        radius = [geodesic_m(lat0, lon0, lat, lon) for lon, lat, _ in rings[0]]
        expected = math.sqrt(10e3**2 - (alt - h0) ** 2)
        assert np.median(radius) == pytest.approx(expected, rel=0.01)
        assert max(radius) < 1.03 * expected and min(radius) > 0.97 * expected
        # RFC 7946 3.1.6: an exterior ring runs counter-clockwise (shoelace area > 0).
        lon, lat = np.array(rings[0])[:, 0], np.array(rings[0])[:, 1]
        assert np.sum(lon[:-1] * lat[1:] - lon[1:] * lat[:-1]) > 0


def test_export_needs_an_origin(tmp_path):
    small = SCENARIOS.parent / "tests" / "data" / "small_crossing.yaml"
    out = tmp_path / "out"
    solved(small, out)
    for fmt in ("kml", "qgc-plan", "gpx"):
        r = runner.invoke(app, ["export", str(out), "--format", fmt, "-o", str(tmp_path / "x")])
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert r.exit_code == 2 and len(lines) == 1 and "has no origin" in lines[0]
        assert not (tmp_path / "x").exists()
    # Placed with --origin: A, 30 km west of the origin, lies 30 km from it, due west.
    from radarplan.inputs.geodesy import geodesic_m

    path = tmp_path / "placed.geojson"
    r = runner.invoke(app, ["export", str(out), "--format", "geojson", "-o", str(path),
                            "--origin", "46.0,8.0"])
    assert r.exit_code == 0, r.output
    a = next(f for f in json.loads(path.read_text())["features"]
             if f["properties"]["kind"] == "route_point" and f["properties"]["name"] == "A")
    lon, lat, _ = a["geometry"]["coordinates"]
    assert geodesic_m(46.0, 8.0, lat, lon) == pytest.approx(30e3, rel=2e-3)
    assert lon < 8.0 and lat == pytest.approx(46.0, abs=0.01)
    # Its exposures (the crossing has some) are KML lines flown in their own time spans.
    kml = tmp_path / "placed.kml"
    r = runner.invoke(app, ["export", str(out), "--format", "kml", "-o", str(kml),
                            "--origin", "46.0,8.0", "--start-utc", "2026-06-01T12:00:00Z"])
    assert r.exit_code == 0, r.output
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    tr = read_columns(out / "trajectory.csv")
    spans = [p.find("k:TimeSpan", ns) for p in ET.parse(kml).getroot().iter(f"{{{ns['k']}}}Placemark")
             if p.find("k:name", ns).text.startswith("exposure")]
    assert spans and all(s is not None for s in spans)
    first = tr["time_s"][np.argmax(tr["pd_network"] > 0.2)]
    begin = spans[0].find("k:begin", ns).text
    assert begin.startswith("2026-06-01T12:") and spans[0].find("k:end", ns).text > begin
    start = 12 * 3600
    h, m_, sec = begin[11:23].split(":")
    assert int(h) * 3600 + int(m_) * 60 + float(sec) - start == pytest.approx(first, abs=0.11)
    for bad in ("46", "95,8", "x,y"):
        r = runner.invoke(app, ["export", str(out), "--format", "kml", "-o",
                                str(tmp_path / "y"), "--origin", bad])
        assert r.exit_code == 2 and "--origin: needs LAT,LON" in r.output, r.output


def _own_network_pd(x, y, h, radars, range_m=5000.0, antenna_m=10.0):
    """Network Pd of the high-gap fence at -20 dBsm (its RCS has no peaks), by the test's
    own Swerling I radar equation on the 4/3-Earth sphere (law of cosines)."""
    snr0 = math.log(1e-6) / math.log(0.2) - 1
    miss = np.ones(np.shape(x))
    for rx, ry in radars:
        r1, r2 = K_R + antenna_m, K_R + h
        theta = np.hypot(x - rx, y - ry) / K_R
        slant_sq = (r2 - r1) ** 2 + 4 * r1 * r2 * np.sin(theta / 2) ** 2
        snr = snr0 * (range_m**2 / slant_sq) ** 2
        miss = miss * (1 - np.exp(math.log(1e-6) / (1 + snr)))
    return 1 - miss


def test_the_planner_climbs_through_a_gap_that_is_open_only_high(tmp_path):
    fence = [(0.0, y * 1e3) for y in range(-30, 31, 10)]
    # The gap the route points at is covered low for longer than an exposure may last.
    low = _own_network_pd(np.linspace(-3e3, 3e3, 601), 5e3, 500.0, fence)
    assert (low > 0.2).sum() * 10.0 / 231.0 > 15.0     # metres covered / top speed > t_exp
    out = tmp_path / "gap"
    solved(SCENARIOS.parent / "tests" / "data" / "high_gap.yaml", out)
    tr = read_columns(out / "trajectory.csv")
    assert tr["distance_km"][-1] < 125.0                 # through the gap, not round (135)
    at_fence = np.argmin(np.abs(tr["x_km"]))
    assert tr["h_m"][at_fence] > 2000.0
    assert abs(tr["y_km"][at_fence] - 5.0) < 2.0
    pd = _own_network_pd(tr["x_km"] * 1e3, tr["y_km"] * 1e3, tr["h_m"], fence)
    above = np.flatnonzero(pd > 0.2 * 1.02)
    assert above.size == 0 or (tr["time_s"][above[-1]] - tr["time_s"][above[0]]) <= 15.0


SITES = """
name: sites
origin: {lat_deg: 46.0, lon_deg: 8.0}
radar_files:
  - file: sites.csv
    defaults: {detection: {rcs_dbsm: -20, pd: 0.2}, antenna_height_m: 20}
  - file: sites.geojson
    defaults: {detection: {rcs_dbsm: -20, pd: 0.2}}
route:
  start: {name: A, lat_deg: 46.1, lon_deg: 7.3, altitude_m: 800}
  end: {name: B, lat_deg: 46.2, lon_deg: 8.9}
"""


def _sites(tmp_path, csv_text, features=None):
    (tmp_path / "sites.csv").write_text(csv_text)
    feats = features if features is not None else [
        {"type": "Feature", "geometry": {"type": "Point", "coordinates": [7.9, 45.6, 300.0]},
         "properties": {"name": "G1", "range_km": 30}}]
    (tmp_path / "sites.geojson").write_text(json.dumps({"type": "FeatureCollection",
                                                        "features": feats}))
    return _scenario(tmp_path, SITES)


def test_radar_sites_come_from_csv_and_geojson(tmp_path):
    from radarplan.inputs.geodesy import geodesic_m

    s = load_scenario(_sites(tmp_path, "name,lat_deg,lon_deg,range_km,band\n"
                                       "S1,45.8,8.2,40,S\nS2,46.3,8.4,35,X\n"))
    names = [r.name for r in s.radars]
    assert names == ["S1", "S2", "G1"]
    for r, (lat, lon) in zip(s.radars, [(45.8, 8.2), (46.3, 8.4), (45.6, 7.9)], strict=True):
        assert math.hypot(r.x_km, r.y_km) * 1e3 == pytest.approx(
            geodesic_m(46.0, 8.0, lat, lon), abs=1e-3)
    assert s.radars[0].antenna_height_m == 20.0 and s.radars[2].altitude_m == 300.0
    assert s.radars[1].detection.range_km == 35.0 and s.radars[1].band == "X"


@pytest.mark.parametrize("csv_text, features, expected", [
    ("name,lat_deg,lon_deg,range_km\nS1,45.8,8.2,forty\n", None,
     "sites.csv:2: range_km: must be a number"),
    ("name,lat_deg,lon_deg,range_km\nS1,45.8,8.2,40\nS1,46.3,8.4,35\n", None,
     "sites.csv:3: name: duplicate radar name 'S1'"),
    ("name,lat_deg,lon_deg\nS1,45.8,8.2\n", None, "sites.csv:2: range_km: missing"),
    ("name,lat_deg,lon_deg,range_km\nS1,45.8,8.2,40\n",
     [{"type": "Feature", "geometry": {"type": "LineString", "coordinates": []}}],
     "sites.geojson: feature 1: needs a Point geometry"),
])
def test_bad_radar_sites_name_file_and_row(tmp_path, csv_text, features, expected):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_sites(tmp_path, csv_text, features))
    assert str(exc.value).startswith(expected), str(exc.value)
    assert len(exc.value.problems) == 1


def test_the_nlp_never_hides_what_the_exact_mask_sees():
    import casadi as ca

    world = build_world(load_scenario(RIDGE))
    rng = np.random.default_rng(3)
    n = 4000
    x = np.zeros((6, n))
    x[0], x[1], x[3] = rng.uniform(-68e3, 68e3, n), rng.uniform(-58e3, 58e3, n), 200.0
    x[2] = world.ground_m(x[0], x[1]) + rng.uniform(50.0, 3000.0, n)
    seen = world.visible(x)[0]
    s = ca.SX.sym("s", 6)
    site = (world.radars[0].x_m, world.radars[0].y_m, world.radars[0].h_m)
    smooth = np.array(ca.Function("v", [s], [world._visibility(0, s, site)])(x)).ravel()
    assert seen.sum() > 500 and (~seen).sum() > 500
    assert smooth[seen].min() > 0.99
    assert np.median(smooth[~seen]) < 0.01


def test_coverage_is_drawn_at_three_altitudes_unless_the_flight_is_level():
    from radarplan.results.export import default_altitudes
    # Lowest 1000, median 1000 (most of the flight at the floor), highest 3000: the
    # middle of the range takes the median's place.
    climb = np.r_[np.full(60, 1000.0), np.linspace(1000.0, 3000.0, 40)]
    assert default_altitudes(climb) == [1000.0, 2000.0, 3000.0]
    assert default_altitudes(np.linspace(500.0, 1500.0, 101)) == [500.0, 1000.0, 1500.0]
    assert default_altitudes(np.full(10, 1234.0)) == [1230.0]
