"""The output formats by name, with what each is for: the command line's choices and help
are read from here (kept apart from the writers, whose imports take a second)."""

FIGURE_FORMATS = {"png": "PNG figures", "svg": "SVG figures", "pdf": "PDF figures",
                  "html": "one interactive HTML page (needs radarplan[html])"}
MAP_FORMATS = {"kml": "Google Earth", "geojson": "QGIS", "czml": "Cesium"}
MISSION_FORMATS = {"qgc-plan": "QGroundControl .plan", "mavlink": "MAVLink waypoint list "
                   "(QGC WPL 110)", "gpx": "GPX 1.1 route and track"}
EXPORT_FORMATS = {**MAP_FORMATS, **MISSION_FORMATS}


def choices_help(formats: dict[str, str]) -> str:
    return "; ".join(f"{name}: {what}" for name, what in formats.items()) + "."


__all__ = ["EXPORT_FORMATS", "FIGURE_FORMATS", "MAP_FORMATS", "MISSION_FORMATS", "choices_help"]
