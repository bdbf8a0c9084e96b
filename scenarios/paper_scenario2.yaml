# Scenario 2 of the paper (Sec. 5.2): reconnaissance of T1 and T2 among six radars.
# Table 2 is garbled in the paper; this follows the reading given in docs/reproduction.md. Values not given
# by the paper are marked NOT IN PAPER with the reason for the choice.
name: paper-scenario-2
description: Base -> T1 -> T2 -> base through a six-radar air defence (paper Sec. 5.2).

# Detection reference: Table 2's "detecting range at 0 dBsm".
# NOT IN PAPER: its Pd level. We read it as Pd = P_low = 0.2 (reading B of docs/reproduction.md, which
# fits the paper's 915.7 km route); reading A is pd: 0.5.
# NOT IN PAPER: pfa (1e-6) and site altitude (ground level) for every radar.
# NOT IN PAPER: the paper's radar equation knows no horizon or terrain; its scenarios are
# planned on a flat Earth, with each antenna at its site's altitude.
world: {earth: flat}

radars:
  - name: R1
    band: L
    x_km: 136
    y_km: 192
    detection: {range_km: 268, rcs_dbsm: 0, pd: 0.2}
    antenna_height_m: 0
    role: long-range surveillance, warns R4 and R6
  - name: R2
    band: S
    x_km: 280
    y_km: 160
    detection: {range_km: 225, rcs_dbsm: 0, pd: 0.2}
    antenna_height_m: 0
    role: long-range surveillance, warns R3 and R5
  - name: R3
    band: Ku
    x_km: 240
    y_km: 120
    detection: {range_km: 120, rcs_dbsm: 0, pd: 0.2}
    antenna_height_m: 0
    role: medium-range fire control, guards R2
  - name: R4
    band: Ku
    x_km: 120
    y_km: 136
    detection: {range_km: 120, rcs_dbsm: 0, pd: 0.2}
    antenna_height_m: 0
    role: medium-range fire control, guards R1
  - name: R5
    band: X
    x_km: 264
    y_km: 256
    detection: {range_km: 52, rcs_dbsm: 0, pd: 0.2}
    antenna_height_m: 0
    role: short-range fire control, guards T1
  - name: R6
    band: X
    # NOT IN PAPER: R6's position is lost from Table 2. R5 sits at T1 + (16, -16) km,
    # so R6 is placed at T2 + (16, -16) km.
    x_km: 184
    y_km: 304
    detection: {range_km: 52, rcs_dbsm: 0, pd: 0.2}
    antenna_height_m: 0
    role: short-range fire control, guards T2

route:
  start:
    name: base
    x_km: 180
    y_km: 0
    altitude_m: 1000   # NOT IN PAPER: a low-level penetration altitude
  waypoints:
    - {name: T1, x_km: 248, y_km: 272}
    - {name: T2, x_km: 168, y_km: 320}
  end:
    name: base
    x_km: 180
    y_km: 0

uav:   # Table 1 of the paper; the rest as in paper_scenario1.yaml, and NOT IN PAPER
  speed_min_mps: 165
  speed_max_mps: 232
  n_x_min: -2
  n_x_max: 2
  n_y_min: -4
  n_y_max: 4
  n_h_min: -4
  n_h_max: 4
  altitude_min_m: 100     # NOT IN PAPER
  altitude_max_m: 6000    # NOT IN PAPER
  rcs:
    model: peaks
    base_rcs_dbsm: -20
    peak_shape: gaussian  # NOT IN PAPER (see paper_scenario1.yaml)
    width_meaning: fwhm   # NOT IN PAPER
    peaks:
      - {azimuth_deg: 60, rcs_dbsm: 13.01, width_deg: 2}
      - {azimuth_deg: 180, rcs_dbsm: 10, width_deg: 2}
      - {azimuth_deg: 300, rcs_dbsm: 13.01, width_deg: 2}
  fuel:
    flow_unit: lb_per_h   # NOT IN PAPER (see docs/reproduction.md)

game: {t_search_s: 8, t_resp_s: 7, t_loss_s: 60, p_low: 0.2, p_high: 1.0}

objective:
  preset: integrated

solver:
  nodes_per_phase: 12
