# A line of four radars across the route (radarplan's own scenario, for the corridor search).
# The gaps between them are covered at low altitude but open higher: 44 km apart, each
# sees the nose (-20 dBsm) at 20.5 km slant range with Pd = p_low. In the middle of a gap
# two radars see the aircraft at once, so the network Pd is at most p_low only where
# each radar's is at most 0.106, beyond 22.5 km slant range: below about 5 km altitude the
# gap is covered (network Pd 0.24 at 1 km), above it opens (0.16 at 7.6 km).
# Going round the end of the line is about 90 km off the straight route on either side.
name: radar-line-gap
description: Four radars in a line across a 200 km route; the gaps between them open above about 5 km.

world: {earth: flat}

radars:
  - {name: R1, x_km: 0, y_km: -66, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 20.5, rcs_dbsm: -20, pd: 0.2}}
  - {name: R2, x_km: 0, y_km: -22, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 20.5, rcs_dbsm: -20, pd: 0.2}}
  - {name: R3, x_km: 0, y_km: 22, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 20.5, rcs_dbsm: -20, pd: 0.2}}
  - {name: R4, x_km: 0, y_km: 66, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 20.5, rcs_dbsm: -20, pd: 0.2}}

route:
  start: {name: A, x_km: -100, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 100, y_km: 0}

uav:
  speed_min_mps: 165
  speed_max_mps: 232
  altitude_min_m: 100
  altitude_max_m: 8000
  rcs:
    model: peaks
    base_rcs_dbsm: -20
    peak_shape: gaussian
    width_meaning: fwhm
    peaks:
      - {azimuth_deg: 60, rcs_dbsm: 13.01, width_deg: 2}
      - {azimuth_deg: 180, rcs_dbsm: 10, width_deg: 2}
      - {azimuth_deg: 300, rcs_dbsm: 13.01, width_deg: 2}

objective: {preset: integrated}
