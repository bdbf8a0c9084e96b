# A small multi-target loop: base -> T1 -> T2 -> base (about 150 km) past two radars whose
# quiet-aspect coverage (15 km) the legs clear but whose RCS peaks (-7 dBsm: 32 km) reach
# them, so the plan needs quiet sectors and exposures on more than one leg.
name: loop-small
radars:
  - name: R1
    x_km: 30
    y_km: 42
    detection: {range_km: 15, rcs_dbsm: -20, pd: 0.2}
  - name: R2
    x_km: 82
    y_km: 0
    detection: {range_km: 15, rcs_dbsm: -20, pd: 0.2}
route:
  start: {name: base, x_km: 0, y_km: 0, altitude_m: 1000}
  waypoints:
    - {name: T1, x_km: 60, y_km: 25}
    - {name: T2, x_km: 60, y_km: -25}
  end: {name: base, x_km: 0, y_km: 0}
