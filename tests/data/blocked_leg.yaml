# A radar sits on the straight line from A to B: its quiet-aspect coverage (20 km) is far
# too wide to cross in one 15 s exposure, so the plan must go around it.
name: blocked-leg
radars:
  - name: R1
    x_km: 0
    y_km: 0
    detection: {range_km: 20, rcs_dbsm: -20, pd: 0.2}
route:
  start: {name: A, x_km: -60, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 60, y_km: 0}
objective: {preset: min_time}  # a straight warm start, right through the coverage
solver: {schedule_candidates: 1}
