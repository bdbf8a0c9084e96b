"""Commented scenario templates to start from (``radarplan init``): each plans as it
stands, in seconds, and names the fields a user changes first."""

GAME = """\
game:
  p_low: 0.2            # stealth: network Pd at most this
  t_search_s: 8         # an exposure lasts at most t_search_s + t_resp_s (the paper's 15 s)
  t_resp_s: 7
  t_loss_s: 60          # and the radars lose the track after this long in stealth
"""

PLANE = f"""\
# A scenario to start from: one radar beside a 60 km leg. Every field and its unit is in
# docs/scenario.md; `radarplan validate` checks a scenario, `radarplan solve` plans it.
name: my-scenario
description: one radar beside a 60 km leg

{GAME}
radars:
  - name: R1
    x_km: 0             # the local frame: x east, y north, in km
    y_km: 15
    # The radar equation's reference: this -20 dBsm target is seen with Pd 0.2 at 10 km.
    detection: {{range_km: 10, rcs_dbsm: -20, pd: 0.2}}

route:
  start: {{name: A, x_km: -30, y_km: 0, altitude_m: 1000}}
  waypoints: []         # e.g. [{{name: T1, x_km: 0, y_km: -10}}]
  end: {{name: B, x_km: 30, y_km: 0}}

objective: {{preset: integrated}}   # or min_time, min_detection, min_fuel, or weights
"""

GEO = f"""\
# A scenario to start from, placed on the globe: sites by latitude and longitude (WGS84)
# about an origin, planned on the 4/3 Earth whose horizon hides low flight. Every field
# and its unit is in docs/scenario.md; `radarplan validate` checks it, `radarplan solve`
# plans it, and `radarplan export RESULT --format qgc-plan` writes it as a mission.
name: my-geo-scenario
description: one radar beside a 60 km leg, on the globe

origin: {{lat_deg: 46.0, lon_deg: 8.0}}

{GAME}
radars:
  - name: R1
    lat_deg: 46.135     # about 15 km north of the origin
    lon_deg: 8.0
    altitude_m: 0
    antenna_height_m: 10
    detection: {{range_km: 10, rcs_dbsm: -20, pd: 0.2}}

route:
  start: {{name: A, lat_deg: 46.0, lon_deg: 7.6128, altitude_m: 1000}}   # 30 km west
  waypoints: []
  end: {{name: B, lat_deg: 46.0, lon_deg: 8.3872}}                       # 30 km east

objective: {{preset: integrated}}
"""

TEMPLATES = {"plane": PLANE, "geo": GEO}

__all__ = ["GEO", "PLANE", "TEMPLATES"]
