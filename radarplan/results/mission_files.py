"""A result as a mission a ground station or an autopilot loads: QGroundControl's `.plan`
(JSON), the MAVLink waypoint list (`QGC WPL 110` text, which QGroundControl, Mission
Planner and MAVProxy read) and GPX 1.1 (the route, and the whole track with its times).

The planned track is reduced to waypoints (``reduce``): a waypoint is added where the
track strays more than ``cross_track_m`` sideways, or ``altitude_m`` up or down, from the
straight leg between the waypoints around it (Douglas-Peucker), and every route point of
the scenario is one.  Altitudes are above mean sea level (MAVLink's global frame); each
leg's speed is the mean speed the plan flies along it, commanded as an airspeed change
before the leg where it differs from the last one commanded.
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path

import numpy as np

from radarplan.inputs.scenario import Scenario
from radarplan.results.export import ExportError, iso_utc
from radarplan.results.figures import Trajectory

# MAVLink's MAV_CMD and MAV_FRAME values (common.xml).
NAV_WAYPOINT, DO_CHANGE_SPEED = 16, 178
FRAME_GLOBAL, FRAME_MISSION = 0, 2
AIRSPEED = 0            # DO_CHANGE_SPEED's speed type
FIXED_WING, PX4 = 1, 12  # MAV_TYPE, MAV_AUTOPILOT as QGroundControl's plan files name them
# A speed change under this is not commanded: below what an airspeed hold resolves.
SPEED_STEP_MPS = 1.0


@dataclass(frozen=True)
class Waypoint:
    name: str
    lat_deg: float
    lon_deg: float
    alt_m: float         # above mean sea level
    t_s: float           # when the plan reaches it
    speed_mps: float     # the mean speed of the leg that ends here (the first: its own)


@dataclass(frozen=True)
class MissionRoute:
    name: str
    start_utc: datetime
    waypoints: list[Waypoint]
    # the whole track, for GPX's <trk>
    t_s: np.ndarray
    lat_deg: np.ndarray
    lon_deg: np.ndarray
    alt_m: np.ndarray


def reduce(x_m: np.ndarray, y_m: np.ndarray, h_m: np.ndarray, cross_track_m: float,
           altitude_m: float, keep: list[int] = ()) -> list[int]:
    """Indices of the track samples kept as waypoints: its ends, ``keep``, and, between
    two kept, the sample furthest off the straight leg between them (sideways over
    ``cross_track_m`` or in height over ``altitude_m``) until none is."""
    n = x_m.size
    kept = sorted({0, n - 1, *(int(k) for k in keep)})
    out = set(kept)
    stack = list(zip(kept[:-1], kept[1:], strict=True))
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        i = np.arange(a + 1, b)
        dx, dy = x_m[b] - x_m[a], y_m[b] - y_m[a]
        length2 = dx * dx + dy * dy
        s = np.clip(((x_m[i] - x_m[a]) * dx + (y_m[i] - y_m[a]) * dy) / length2, 0.0, 1.0) \
            if length2 > 0 else np.zeros(i.size)
        side = np.hypot(x_m[a] + s * dx - x_m[i], y_m[a] + s * dy - y_m[i])
        up = np.abs(h_m[a] + s * (h_m[b] - h_m[a]) - h_m[i])
        excess = np.maximum(side / cross_track_m, up / altitude_m)
        k = int(np.argmax(excess))
        if excess[k] > 1.0:
            j = int(i[k])
            out.add(j)
            stack += [(a, j), (j, b)]
    return sorted(out)


def mission_route(tr: Trajectory, scenario: Scenario, start_utc: datetime,
                  cross_track_m: float, altitude_m: float) -> MissionRoute:
    """A result's track (``trajectory.csv``) as waypoints on the globe."""
    if scenario.origin is None:
        raise ExportError(f"scenario {scenario.name!r} has no origin: mission files need "
                          "one (give it with --origin LAT,LON, or origin: {lat_deg: ..., "
                          "lon_deg: ...} in the scenario)")
    x, y, h, v = tr["x_km"] * 1e3, tr["y_km"] * 1e3, tr["h_m"], tr["v_mps"]
    lat, lon = scenario.origin.frame().to_geodetic(x, y)
    # Each route point is where its leg ends: the last sample before the next leg.
    leg = np.asarray(tr["leg"], dtype=int)
    ends = [*np.flatnonzero(np.diff(leg) != 0).tolist(), leg.size - 1]
    names = {0: scenario.route.points()[0].name}
    names.update(zip(ends, (p.name for p in scenario.route.points()[1:]), strict=False))
    kept = reduce(x, y, h, cross_track_m, altitude_m, list(names))
    waypoints = []
    for k, j in enumerate(kept):
        leg_speed = v[kept[k - 1] if k else 0:j + 1]
        # 1e-7 degrees (about 1 cm) and 0.1 m: what every format writes.
        waypoints.append(Waypoint(names.get(j, f"WP{k}"), round(float(lat[j]), 7),
                                  round(float(lon[j]), 7), round(float(h[j]), 1),
                                  float(tr.t[j]), round(float(np.mean(leg_speed)), 2)))
    return MissionRoute(scenario.name, start_utc, waypoints, tr.t, lat, lon, h)


def _items(route: MissionRoute) -> list[tuple[int, int, list[float]]]:
    """(command, frame, seven params) of each mission item after home: the waypoints, a
    speed change before each leg whose speed differs from the last commanded."""
    items, commanded = [], None
    for wp in route.waypoints[1:]:
        if commanded is None or abs(wp.speed_mps - commanded) >= SPEED_STEP_MPS:
            commanded = wp.speed_mps
            items.append((DO_CHANGE_SPEED, FRAME_MISSION, [AIRSPEED, commanded, -1, 0, 0, 0, 0]))
        items.append((NAV_WAYPOINT, FRAME_GLOBAL, [0, 0, 0, math.nan, wp.lat_deg, wp.lon_deg,
                                                   wp.alt_m]))
    return items


def write_qgc_plan(route: MissionRoute, path: Path) -> None:
    home = route.waypoints[0]
    items = [{"type": "SimpleItem", "autoContinue": True, "command": command,
              "doJumpId": k, "frame": frame,
              # JSON has no NaN: QGroundControl writes an unset yaw as null.
              "params": [None if isinstance(p, float) and math.isnan(p) else p
                         for p in params]}
             for k, (command, frame, params) in enumerate(_items(route), start=1)]
    plan = {"fileType": "Plan", "version": 1, "groundStation": "radarplan",
            "mission": {"version": 2, "firmwareType": PX4, "vehicleType": FIXED_WING,
                        "cruiseSpeed": round(float(np.mean([w.speed_mps
                                                            for w in route.waypoints])), 2),
                        "hoverSpeed": 0, "items": items,
                        "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_m]},
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2}}
    path.write_text(json.dumps(plan, indent=2, allow_nan=False) + "\n")


def write_mavlink(route: MissionRoute, path: Path) -> None:
    home = route.waypoints[0]
    rows = [(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, [0, 0, 0, 0, home.lat_deg, home.lon_deg,
                                                home.alt_m])]
    rows += [(k, 0, frame, command, [0.0 if isinstance(p, float) and math.isnan(p) else p
                                     for p in params])
             for k, (command, frame, params) in enumerate(_items(route), start=1)]
    lines = ["QGC WPL 110"]
    for index, current, frame, command, params in rows:
        lines.append("\t".join([str(index), str(current), str(frame), str(command),
                                *(f"{float(p):.7f}" for p in params), "1"]))
    path.write_text("\n".join(lines) + "\n")


def write_gpx(route: MissionRoute, path: Path) -> None:
    ns = "http://www.topografix.com/GPX/1/1"
    ET.register_namespace("", ns)
    gpx = ET.Element(f"{{{ns}}}gpx", version="1.1", creator="radarplan")
    meta = ET.SubElement(gpx, f"{{{ns}}}metadata")
    ET.SubElement(meta, f"{{{ns}}}name").text = route.name
    ET.SubElement(meta, f"{{{ns}}}time").text = iso_utc(route.start_utc)

    def point(parent, tag, lat, lon, alt, t_s):
        p = ET.SubElement(parent, f"{{{ns}}}{tag}", lat=f"{lat:.7f}", lon=f"{lon:.7f}")
        ET.SubElement(p, f"{{{ns}}}ele").text = f"{alt:.1f}"
        ET.SubElement(p, f"{{{ns}}}time").text = iso_utc(route.start_utc + timedelta(seconds=t_s))
        return p

    rte = ET.SubElement(gpx, f"{{{ns}}}rte")
    ET.SubElement(rte, f"{{{ns}}}name").text = f"{route.name}: waypoints"
    for wp in route.waypoints:
        p = point(rte, "rtept", wp.lat_deg, wp.lon_deg, wp.alt_m, wp.t_s)
        ET.SubElement(p, f"{{{ns}}}name").text = wp.name
        ET.SubElement(p, f"{{{ns}}}desc").text = f"leg speed {wp.speed_mps:.1f} m/s"
    trk = ET.SubElement(gpx, f"{{{ns}}}trk")
    ET.SubElement(trk, f"{{{ns}}}name").text = f"{route.name}: planned track"
    seg = ET.SubElement(trk, f"{{{ns}}}trkseg")
    for t, lat, lon, alt in zip(route.t_s, route.lat_deg, route.lon_deg, route.alt_m,
                                strict=True):
        point(seg, "trkpt", float(lat), float(lon), float(alt), float(t))
    ET.ElementTree(gpx).write(path, encoding="utf-8", xml_declaration=True)


WRITERS = {"qgc-plan": write_qgc_plan, "mavlink": write_mavlink, "gpx": write_gpx}

__all__ = ["MissionRoute", "WRITERS", "Waypoint", "mission_route", "reduce"]
