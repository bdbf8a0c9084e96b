# A radar on the southern plain and a transit behind a ridge: flown low in the ridge's
# shadow the route is hidden although it lies well inside the radar's range.  The DEM is
# synthetic (make_dem.py writes it); terrain/ridge.asc is in this scenario's frame.
name: ridge
description: East-west transit in the radar shadow of a ridge (terrain masking demo).
# The frame's origin on the globe: trajectory.csv gains lat_deg/lon_deg, and the result
# exports to KML, GeoJSON and CZML.  The synthetic DEM is placed in this frame.
origin: {lat_deg: 46.0, lon_deg: 8.0}
world:
  earth: sphere          # 4/3 effective Earth radius (the default)
  terrain: {file: ridge.asc}
radars:
  - name: SR1
    band: S
    x_km: 0
    y_km: -45
    antenna_height_m: 15  # on the plain; the site's altitude comes from the DEM
    detection: {range_km: 70, rcs_dbsm: -20, pd: 0.2}
route:
  start: {name: A, x_km: -60, y_km: 0, altitude_m: 600}
  end: {name: B, x_km: 60, y_km: 0}
uav:
  min_agl_m: 100
  altitude_min_m: 100
  altitude_max_m: 6000
objective: {preset: integrated}
