# A closed fence of five radars across the route, thin where neighbours overlap
# (radarplan's own scenario, for the corridor search). Each sees the nose (-20 dBsm) at
# 18.6 km with Pd = p_low; 40 km apart, the midpoint between two is covered (network
# Pd 0.23 at 1 km altitude: each radar sees 0.125) but only over a waist of about 8 km
# across the fence, crossed at top speed in 36 s, within t_exposure (25 + 20 s). Straight
# ahead the route runs over R3 (37 km of coverage, too long for one exposure); round the
# end of the fence it is about 280 km; through a waist about 204 km with one exposure.
name: fence-waist
description: A closed fence of five radars whose overlaps are thin enough to cross in one exposure.

world: {earth: flat}

radars:
  - {name: R1, x_km: 0, y_km: -80, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 18.6, rcs_dbsm: -20, pd: 0.2}}
  - {name: R2, x_km: 0, y_km: -40, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 18.6, rcs_dbsm: -20, pd: 0.2}}
  - {name: R3, x_km: 0, y_km: 0, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 18.6, rcs_dbsm: -20, pd: 0.2}}
  - {name: R4, x_km: 0, y_km: 40, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 18.6, rcs_dbsm: -20, pd: 0.2}}
  - {name: R5, x_km: 0, y_km: 80, altitude_m: 0, antenna_height_m: 0,
     detection: {range_km: 18.6, rcs_dbsm: -20, pd: 0.2}}

route:
  start: {name: A, x_km: -100, y_km: 0, altitude_m: 1000}
  end: {name: B, x_km: 100, y_km: 0}

uav:
  speed_min_mps: 165
  speed_max_mps: 232
  altitude_min_m: 100
  altitude_max_m: 1500
  rcs:
    model: peaks
    base_rcs_dbsm: -20
    peak_shape: gaussian
    width_meaning: fwhm
    peaks:
      - {azimuth_deg: 60, rcs_dbsm: 13.01, width_deg: 2}
      - {azimuth_deg: 180, rcs_dbsm: 10, width_deg: 2}
      - {azimuth_deg: 300, rcs_dbsm: 13.01, width_deg: 2}

game: {t_search_s: 25, t_resp_s: 20, t_loss_s: 60, p_low: 0.2}

objective: {preset: integrated}
