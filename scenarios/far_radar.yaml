# Nothing to avoid: one radar 300 km from a 200 km leg.  Even its loudest aspect (the
# peaks at 13 dBsm) cannot reach the route with Pd near p_low, so the plan is the
# objective's own optimum with no exposure.  The build-once benchmark's smallest case.
name: far-radar
description: One radar far beside a 200 km transit.
radars:
  - {name: R1, x_km: 0, y_km: 300, detection: {range_km: 35.82, rcs_dbsm: -20, pd: 0.2}}
route:
  start: {name: A, x_km: -100, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 100, y_km: 0}
objective: {preset: integrated}
