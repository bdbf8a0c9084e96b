# A pop-up threat on Scenario 1 (radarplan simulate).
# Scenario 1 of the paper (Sec. 5.1): crossing between two radars.
# Values not given by the paper are marked NOT IN PAPER with the reason for the choice.
name: popup-threat
description: Scenario 1 of the paper with a short-range radar that switches on mid-route, 24 km ahead of the aircraft.

# NOT IN PAPER: the paper's radar equation knows no horizon or terrain; its scenarios are
# planned on a flat Earth, with each antenna at its site's altitude.
world: {earth: flat}

radars:
  - name: R1
    band: X          # NOT IN PAPER: the RCS model is given "for X bands"
    x_km: 0
    y_km: 40
    altitude_m: 0    # NOT IN PAPER: radars at ground level
    antenna_height_m: 0
    # Paper: "for a target with RCS -20 dBsm the detecting range is 35.82 km".
    # NOT IN PAPER: the Pd level of that range. We read it as Pd = P_low = 0.2
    # (reading B of docs/reproduction.md: the straight line then stays just below P_low, as the text
    # says "just leaves from exposure"). Reading A is pd: 0.5.
    detection: {range_km: 35.82, rcs_dbsm: -20, pd: 0.2}
    pfa: 1.0e-6      # NOT IN PAPER: a common search-radar value
  - name: R2
    band: X
    x_km: 0
    y_km: -40
    altitude_m: 0
    antenna_height_m: 0
    detection: {range_km: 35.82, rcs_dbsm: -20, pd: 0.2}
    pfa: 1.0e-6

# Learnt of in flight: `radarplan simulate` re-plans the rest of the mission when it appears.
threats:
  - name: T1
    x_km: 40
    y_km: 0
    altitude_m: 0
    antenna_height_m: 0
    detection: {range_km: 12, rcs_dbsm: -20, pd: 0.2}
    appears_at_s: 550

# The defaults: a 60 s horizon manoeuvre verified within 1 s of the threat's appearance,
# the rest of the route planned while it is flown.
replan:
  deadline_s: 1
  horizon_s: 60

route:
  start:
    name: A
    x_km: -90
    y_km: 0
    altitude_m: 1000   # NOT IN PAPER: a low-level penetration altitude
    # speed_mps and heading_deg NOT IN PAPER: left free for the optimiser
  end:
    name: B
    x_km: 90
    y_km: 0
    # altitude_m NOT IN PAPER: free at arrival

uav:   # Table 1 of the paper unless marked
  speed_min_mps: 165
  speed_max_mps: 232
  n_x_min: -2
  n_x_max: 2
  n_y_min: -4
  n_y_max: 4
  n_h_min: -4
  n_h_max: 4
  altitude_min_m: 100     # NOT IN PAPER: terrain clearance
  altitude_max_m: 6000    # NOT IN PAPER: within the fuel fit's plausible range
  gamma_min_deg: -30      # NOT IN PAPER
  gamma_max_deg: 30       # NOT IN PAPER
  rcs:
    model: peaks
    base_rcs_dbsm: -20        # paper: mean -20 dBsm
    # NOT IN PAPER: the base curve shape (flat here) and the peak shape and width meaning.
    # Gaussian peaks whose 2 deg is the full width at half maximum.
    peak_shape: gaussian
    width_meaning: fwhm
    peaks:
      - {azimuth_deg: 60, rcs_dbsm: 13.01, width_deg: 2}
      - {azimuth_deg: 180, rcs_dbsm: 10, width_deg: 2}
      - {azimuth_deg: 300, rcs_dbsm: 13.01, width_deg: 2}
  fuel:
    f1_per_mps2: 0.05
    f2_per_radps: 3.18
    flow_unit: lb_per_h   # NOT IN PAPER: docs/reproduction.md explains why lb/h fits the reported fuel

game:
  t_search_s: 8
  t_resp_s: 7
  t_loss_s: 60
  p_low: 0.2
  p_high: 1.0

objective:
  preset: integrated

solver:
  nodes_per_phase: 12
