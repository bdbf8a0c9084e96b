# The end B lies 40 km from the radar: outside its range at the nose or tail (-25 dBsm:
# 25.2 km), inside it abeam (-10 dBsm: 53.3 km).
name: beam-end
radars:
  - name: R1
    x_km: 60
    y_km: 40
    detection: {range_km: 30, rcs_dbsm: -20, pd: 0.2}
route:
  start: {name: A, x_km: -60, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 60, y_km: 0}
uav:
  rcs: {model: table, file: beam_rcs.csv}
objective: {preset: min_time}
