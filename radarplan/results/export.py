"""A result on the map: KML (Google Earth), GeoJSON (QGIS) and CZML (Cesium).

Every format carries the same content, gathered once in a ``MapContent``: the time-tagged
track, its exposure stretches (Pd above p_low), the route points, the radars, and each
radar's coverage (its own Pd above p_low at the quietest aspect) as polygons at a few
altitudes, drawn from the world's exact detection (horizon and terrain included).  Positions are
WGS84 longitude, latitude and altitude above mean sea level.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from radarplan.inputs.geodesy import LocalFrame
from radarplan.inputs.scenario import Scenario
from radarplan.physics.models.radar import db_to_linear
from radarplan.physics.models.rcs import quietest_rcs_dbsm
from radarplan.physics.world import World
from radarplan.planning.verify import exposure_intervals
from radarplan.results.figures import Trajectory

RED, BLUE, GREY = (220, 20, 20), (30, 100, 220), (120, 120, 120)
COORD_DIGITS = 7   # decimal places of a degree written: about 1 cm


class ExportError(Exception):
    """The result cannot be exported (one line, naming the file)."""


Ring = list[tuple[float, float, float]]   # (lon, lat, alt) around a polygon


@dataclass
class MapContent:
    name: str
    start_utc: datetime
    t_s: np.ndarray
    lon: np.ndarray
    lat: np.ndarray
    alt_m: np.ndarray
    exposures: list[tuple[int, int]]                     # sample index ranges
    route: list[tuple[str, float, float, float]]        # name, lon, lat, alt
    radars: list[tuple[str, float, float, float]]
    # (radar, altitude) -> polygons, each its outer ring then its holes
    coverage: dict[tuple[str, float], list[list[Ring]]] = field(default_factory=dict)

    def when(self, t_s: float) -> datetime:
        return self.start_utc + timedelta(seconds=float(t_s))


def mission_of(tr: Trajectory, scenario: Scenario, world: World, start_utc: datetime,
               altitudes_m: list[float] | None = None) -> MapContent:
    if scenario.origin is None:
        raise ExportError(f"scenario {scenario.name!r} has no origin: map formats need one "
                          "(give it with --origin LAT,LON, or origin: {lat_deg: ..., "
                          "lon_deg: ...} in the scenario)")
    frame = scenario.origin.frame()
    x, y, h = tr["x_km"] * 1e3, tr["y_km"] * 1e3, tr["h_m"]
    lat, lon = frame.to_geodetic(x, y)
    above = exposure_intervals(tr.t, tr["pd_network"], scenario.game.p_low)
    exposures = [(int(np.searchsorted(tr.t, a)), int(np.searchsorted(tr.t, b)))
                 for a, b in above]
    route = []
    for k, p in enumerate(scenario.route.points()):
        plat, plon = frame.to_geodetic(p.x_km * 1e3, p.y_km * 1e3)
        alt = p.altitude_m if p.altitude_m is not None else float(
            h[0] if k == 0 else h[-1])
        route.append((p.name, float(plon), float(plat), float(alt)))
    radars = []
    for spec, r in zip(scenario.radars, world.radars, strict=True):
        rlat, rlon = frame.to_geodetic(r.x_m, r.y_m)
        radars.append((spec.name, float(rlon), float(rlat), float(r.h_m)))
    if altitudes_m is None:
        altitudes_m = default_altitudes(h)
    coverage = {}
    for a in altitudes_m:
        for name, polygons in _coverage(world, scenario, frame, x, y, a).items():
            coverage[(name, a)] = polygons
    return MapContent(scenario.name, start_utc, tr.t, lon, lat, h, exposures, route, radars,
                   coverage)


def default_altitudes(h_m: np.ndarray) -> list[float]:
    """The flight's lowest, median and highest altitude (to 10 m); where the median
    rounds onto an end, the middle of the range instead; one level for a level flight."""
    low, mid, high = (round(float(v), -1) for v in np.percentile(h_m, [0, 50, 100]))
    if mid in (low, high):
        mid = round(0.5 * (low + high), -1)
    return sorted({low, mid, high})


def _coverage(world: World, scenario: Scenario, frame: LocalFrame, x, y,
              altitude_m: float) -> dict[str, list[list[Ring]]]:
    """Per radar, polygons (outer ring, then holes) where it sees the quietest aspect
    with Pd above p_low, at one altitude, over the flight and the radars' surroundings."""
    import contourpy

    if not world.radars:
        return {}
    xs = np.concatenate([x, [r.x_m for r in world.radars]])
    ys = np.concatenate([y, [r.y_m for r in world.radars]])
    half = 0.65 * max(np.ptp(xs), np.ptp(ys), 1e4)
    cx, cy = 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())
    quiet = float(db_to_linear(quietest_rcs_dbsm(world.rcs)))
    gx, gy, pd = world.network_pd_grid((cx - half, cx + half, cy - half, cy + half),
                                       altitude_m, quiet, each=True)
    out = {}
    for spec, radar_pd in zip(scenario.radars, pd, strict=True):
        gen = contourpy.contour_generator(gx, gy, radar_pd, fill_type="OuterOffset")
        polygons = []
        for points, offsets in zip(*gen.filled(scenario.game.p_low, 2.0), strict=True):
            rings = []
            for k, (a, b) in enumerate(zip(offsets[:-1], offsets[1:], strict=True)):
                lat, lon = frame.to_geodetic(points[a:b, 0], points[a:b, 1])
                # RFC 7946 and KML: the outer ring counter-clockwise, holes clockwise.
                if (_signed_area(lon, lat) > 0) != (k == 0):
                    lon, lat = lon[::-1], lat[::-1]
                rings.append([(float(lo), float(la), float(altitude_m)) for lo, la in
                              zip(lon, lat, strict=True)])
            polygons.append(rings)
        out[spec.name] = polygons
    return out


def _signed_area(x: np.ndarray, y: np.ndarray) -> float:
    """Twice the shoelace area: positive for a counter-clockwise ring."""
    return float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def write(mission: MapContent, fmt: str, path: Path) -> None:
    WRITERS[fmt](mission, path)


def iso_utc(when: datetime) -> str:
    return when.strftime("%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


def _kml(m: MapContent, path: Path) -> None:
    import simplekml

    kml = simplekml.Kml(name=m.name)
    absolute = simplekml.AltitudeMode.absolute
    track = kml.newgxtrack(name=f"{m.name}: flight", altitudemode=absolute)
    track.newwhen([iso_utc(m.when(t)) for t in m.t_s])
    track.newgxcoord(list(zip(m.lon.tolist(), m.lat.tolist(), m.alt_m.tolist(), strict=True)))
    track.style.linestyle.color = simplekml.Color.rgb(*BLUE)
    track.style.linestyle.width = 3
    for k, (a, b) in enumerate(m.exposures, start=1):
        line = kml.newlinestring(
            name=f"exposure {k}: {m.t_s[a]:.1f}-{m.t_s[min(b, m.t_s.size - 1)]:.1f} s",
            coords=list(zip(m.lon[a:b + 1].tolist(), m.lat[a:b + 1].tolist(),
                            m.alt_m[a:b + 1].tolist(), strict=True)), altitudemode=absolute)
        line.timespan.begin = iso_utc(m.when(m.t_s[a]))
        line.timespan.end = iso_utc(m.when(m.t_s[min(b, m.t_s.size - 1)]))
        line.style.linestyle.color = simplekml.Color.rgb(*RED)
        line.style.linestyle.width = 6
    for name, lon, lat, alt in m.route:
        kml.newpoint(name=name, coords=[(lon, lat, alt)], altitudemode=absolute)
    for name, lon, lat, alt in m.radars:
        point = kml.newpoint(name=f"radar {name}", coords=[(lon, lat, alt)],
                             altitudemode=absolute)
        point.style.iconstyle.color = simplekml.Color.rgb(*GREY)
    for (radar, alt), polygons in m.coverage.items():
        folder = kml.newfolder(name=f"{radar}: coverage at {alt:.0f} m (Pd > p_low, quietest "
                                    "aspect)")
        for k, rings in enumerate(polygons, start=1):
            poly = folder.newpolygon(name=f"{radar} coverage at {alt:.0f} m, part {k}",
                                     outerboundaryis=rings[0], innerboundaryis=rings[1:],
                                     altitudemode=absolute)
            poly.style.polystyle.color = simplekml.Color.changealphaint(
                70, simplekml.Color.rgb(*RED))
            poly.style.linestyle.color = simplekml.Color.rgb(*RED)
    kml.save(str(path))


def _position(lon: float, lat: float, alt: float) -> list[float]:
    """1e-7 degrees (about 1 cm) and 1 cm of altitude: no more digits than the plan has."""
    return [round(float(lon), COORD_DIGITS), round(float(lat), COORD_DIGITS),
            round(float(alt), 2)]


def _geojson(m: MapContent, path: Path) -> None:
    def line(a: int, b: int) -> list:
        return [_position(m.lon[i], m.lat[i], m.alt_m[i]) for i in range(a, b)]

    # The flight's sample times are the collection's foreign member "times_s", one per
    # flight coordinate: a property that long is what GIS tools show in their tables.
    features = [{"type": "Feature", "geometry": {"type": "LineString",
                                                 "coordinates": line(0, m.t_s.size)},
                 "properties": {"kind": "flight", "name": m.name,
                                "start_utc": iso_utc(m.start_utc),
                                "end_utc": iso_utc(m.when(m.t_s[-1])),
                                "duration_s": round(float(m.t_s[-1] - m.t_s[0]), 3)}}]
    for k, (a, b) in enumerate(m.exposures, start=1):
        b = min(b + 1, m.t_s.size)
        features.append({"type": "Feature", "geometry": {"type": "LineString",
                                                         "coordinates": line(a, b)},
                         "properties": {"kind": "exposure", "index": k,
                                        "t0_s": float(m.t_s[a]), "t1_s": float(m.t_s[b - 1])}})
    for kind, items in (("route_point", m.route), ("radar", m.radars)):
        for name, lon, lat, alt in items:
            features.append({"type": "Feature",
                             "geometry": {"type": "Point",
                                          "coordinates": _position(lon, lat, alt)},
                             "properties": {"kind": kind, "name": name}})
    for (radar, alt), polygons in m.coverage.items():
        for rings in polygons:
            coords = [[_position(*p) for p in _closed(r)] for r in rings]
            features.append({"type": "Feature",
                             "geometry": {"type": "Polygon", "coordinates": coords},
                             "properties": {"kind": "coverage", "radar": radar,
                                            "altitude_m": alt}})
    path.write_text(json.dumps({"type": "FeatureCollection", "features": features,
                                "times_s": [round(float(t), 3) for t in m.t_s]}))


def _closed(ring: Ring) -> Ring:
    return ring if ring[0] == ring[-1] else [*ring, ring[0]]


def _czml(m: MapContent, path: Path) -> None:
    from czml3 import (
        Clock,
        Color,
        Document,
        Label,
        Packet,
        Point,
        Polyline,
        Position,
        PositionList,
        SolidColorMaterial,
        TimeInterval,
    )
    from czml3 import Path as CzmlPath
    from czml3.properties import PolylineMaterial

    def colour(rgb, alpha=255):
        return SolidColorMaterial(color=Color(rgba=[*rgb, alpha]))

    start, end = m.when(m.t_s[0]), m.when(m.t_s[-1])
    samples = []
    for t, lon, lat, alt in zip(m.t_s, m.lon, m.lat, m.alt_m, strict=True):
        samples += [float(t - m.t_s[0]), float(lon), float(lat), float(alt)]
    packets = [
        Packet(id="document", name=m.name, version="1.0",
               clock=Clock(interval=TimeInterval(start=start, end=end), currentTime=start,
                           multiplier=10)),
        Packet(id="flight", name=f"{m.name}: flight",
               availability=TimeInterval(start=start, end=end),
               position=Position(epoch=start, cartographicDegrees=samples),
               point=Point(pixelSize=8),
               path=CzmlPath(material=PolylineMaterial(solidColor=colour(BLUE)), width=2,
                             leadTime=0, trailTime=float(m.t_s[-1] - m.t_s[0]))),
    ]
    for k, (a, b) in enumerate(m.exposures, start=1):
        b = min(b + 1, m.t_s.size)
        coords = [v for i in range(a, b) for v in (float(m.lon[i]), float(m.lat[i]),
                                                   float(m.alt_m[i]))]
        packets.append(Packet(
            id=f"exposure-{k}", name=f"exposure {k}",
            availability=TimeInterval(start=m.when(m.t_s[a]), end=end),
            polyline=Polyline(positions=PositionList(cartographicDegrees=coords), width=5,
                              material=PolylineMaterial(solidColor=colour(RED)))))
    for kind, items in (("point", m.route), ("radar", m.radars)):
        for name, lon, lat, alt in items:
            packets.append(Packet(id=f"{kind}-{name}", name=name,
                                  position=Position(cartographicDegrees=[lon, lat, alt]),
                                  point=Point(pixelSize=10 if kind == "radar" else 7),
                                  label=Label(text=name)))
    packets += _czml_coverage(m, colour(RED, 60))
    path.write_text(Document(packets=packets).dumps())


def _czml_coverage(m: MapContent, fill) -> list:
    from czml3 import Material, Packet, Polygon, PositionList
    from czml3.properties import PositionListOfLists

    packets = []
    for (radar, alt), polygons in m.coverage.items():
        for j, rings in enumerate(polygons):
            outer = [v for p in rings[0] for v in p]
            holes = [[v for p in r for v in p] for r in rings[1:]]
            polygon = Polygon(positions=PositionList(cartographicDegrees=outer),
                              holes=PositionListOfLists(cartographicDegrees=holes)
                              if holes else None,
                              material=Material(solidColor=fill), perPositionHeight=True)
            packets.append(Packet(id=f"coverage-{radar}-{alt:.0f}m-{j}",
                                  name=f"{radar}: coverage at {alt:.0f} m", polygon=polygon))
    return packets


# One writer for each of formats.MAP_FORMATS.
WRITERS = {"kml": _kml, "geojson": _geojson, "czml": _czml}

__all__ = ["ExportError", "MapContent", "WRITERS", "mission_of", "write"]
