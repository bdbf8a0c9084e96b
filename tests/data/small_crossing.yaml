# A small scenario that solves in seconds: one radar beside a 60 km leg. Its peaks reach
# far beyond its quiet-aspect range, so the aspect's sweep past the 300 deg peak needs
# one exposure, while the base RCS keeps the leg itself stealthy.
name: small-crossing
radars:
  - name: R1
    x_km: 0
    y_km: 15
    detection: {range_km: 10, rcs_dbsm: -20, pd: 0.2}
route:
  start: {name: A, x_km: -30, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 30, y_km: 0}
objective: {preset: integrated}
solver: {schedule_candidates: 1}
