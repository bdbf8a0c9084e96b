# A fence of seven radars 10 km apart across the route.  At low altitude each gap is
# covered for about 4 km (20 s, longer than an exposure may last); above about 2300 m the
# slant range opens the gap the route points at.  Going round the fence's end is about
# 135 km, through the gap 120 km.  A peak-free RCS keeps the case about altitude alone.
name: high-gap
description: A radar fence whose gaps are covered low and open higher.
radars:
  - {name: F1, x_km: 0, y_km: -30, detection: {range_km: 5.0, rcs_dbsm: -20, pd: 0.2}}
  - {name: F2, x_km: 0, y_km: -20, detection: {range_km: 5.0, rcs_dbsm: -20, pd: 0.2}}
  - {name: F3, x_km: 0, y_km: -10, detection: {range_km: 5.0, rcs_dbsm: -20, pd: 0.2}}
  - {name: F4, x_km: 0, y_km: 0, detection: {range_km: 5.0, rcs_dbsm: -20, pd: 0.2}}
  - {name: F5, x_km: 0, y_km: 10, detection: {range_km: 5.0, rcs_dbsm: -20, pd: 0.2}}
  - {name: F6, x_km: 0, y_km: 20, detection: {range_km: 5.0, rcs_dbsm: -20, pd: 0.2}}
  - {name: F7, x_km: 0, y_km: 30, detection: {range_km: 5.0, rcs_dbsm: -20, pd: 0.2}}
route:
  start: {name: A, x_km: -60, y_km: 5, altitude_m: 500}
  end: {name: B, x_km: 60, y_km: 5, altitude_m: 500}
uav:
  rcs: {model: peaks, base_rcs_dbsm: -20, peaks: []}
objective: {preset: min_time}
solver: {planning_budget_s: 240}
