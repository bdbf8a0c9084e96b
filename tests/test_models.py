"""Physics models against values from outside the code (the paper, NOTES.md, textbook
formulas, independent numerical computations)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

from radarplan.physics.models.aircraft import G0, dynamics_function
from radarplan.physics.models.fuel import FLOW_UNITS_TO_KG_PER_S, FuelModel, smooth_abs
from radarplan.physics.models.geometry import azimuth_deg, relative_aspect
from radarplan.physics.models.numeric import evaluate
from radarplan.physics.models.radar import Radar, network_pd, snr_for_pd, swerling1_pd
from radarplan.physics.models.rcs import Peak, PeaksRcs, TableRcs

PAPER_PEAKS = (Peak(60, 13.01, 2), Peak(180, 10, 2), Peak(300, 13.01, 2))


@pytest.mark.parametrize("pd, snr", [(0.2, 7.58), (0.5, 18.93), (0.9, 130.1)])
def test_snr_needed_for_pd_matches_notes(pd, snr):
    assert snr_for_pd(pd, 1e-6) == pytest.approx(snr, rel=1e-3)


def test_swerling1_against_monte_carlo_square_law_detector():
    # Swerling I: complex Gaussian echo of mean power SNR in unit complex noise; the
    # square-law threshold that gives Pfa on noise alone is -ln(Pfa).
    rng = np.random.default_rng(1)
    pfa, snr, n = 1e-2, 5.0, 400_000
    cn = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) / math.sqrt(2)
    echo = (rng.standard_normal(n) + 1j * rng.standard_normal(n)) * math.sqrt(snr / 2)
    detected = np.mean(np.abs(cn + echo) ** 2 > -math.log(pfa))
    assert swerling1_pd(snr, pfa) == pytest.approx(detected, abs=3e-3)


def test_ten_db_more_rcs_is_1778_times_the_range():
    r = Radar("r", 0, 0, 0, ref_range_m=50e3, ref_rcs_m2=1.0, ref_pd=0.5)
    assert r.range_for_pd(0.5, 10.0) / r.range_for_pd(0.5, 1.0) == pytest.approx(1.778, abs=1e-3)


@pytest.mark.parametrize("zero_dbsm_km, minus10_km", [(268, 151), (225, 126), (120, 67), (52, 29)])
def test_table2_minus10_column_from_zero_dbsm_column(zero_dbsm_km, minus10_km):
    r = Radar("r", 0, 0, 0, ref_range_m=zero_dbsm_km * 1e3, ref_rcs_m2=1.0, ref_pd=0.5)
    assert r.range_for_pd(0.5, 0.1) / 1e3 == pytest.approx(minus10_km, abs=0.6)


def test_reference_point_is_reproduced_and_pd_falls_with_range():
    r = Radar("r", 1e3, 2e3, 50.0, ref_range_m=35.82e3, ref_rcs_m2=0.01, ref_pd=0.2)
    assert r.pd(35.82e3**2, 0.01) == pytest.approx(0.2, rel=1e-8)
    assert r.pd(30e3**2, 0.01) > 0.2 > r.pd(40e3**2, 0.01)


def test_scenario1_straight_line_sits_just_below_p_low():
    # NOTES.md: under reading B the straight line at y = 0 peaks at network Pd 0.18.
    radars = [Radar(n, 0.0, y, 0.0, 35.82e3, 0.01, 0.2) for n, y in (("R1", 40e3), ("R2", -40e3))]
    pds = np.array([r.pd(40e3**2 + 1000.0**2, 0.01) for r in radars])
    assert network_pd(pds) == pytest.approx(0.18, abs=0.005)


def test_network_pd_of_independent_radars():
    assert network_pd(np.array([0.5, 0.5])) == pytest.approx(0.75)
    assert network_pd(np.array([[0.1, 0.0], [0.2, 0.0]])).tolist() == pytest.approx([0.28, 0.0])


def _aspect_deg(x, y, heading_deg, rx, ry):
    c, s = relative_aspect(np.array(x, float), np.array(y, float),
                           np.radians(heading_deg), rx, ry)
    return azimuth_deg(c, s)


@pytest.mark.parametrize("heading, radar, expected", [
    (0.0, (10.0, 0.0), 0.0),     # heading east, radar dead ahead
    (0.0, (0.0, -10.0), 90.0),   # radar to the south is off the right wing
    (0.0, (-10.0, 0.0), 180.0),  # behind
    (90.0, (10.0, 0.0), 90.0),   # heading north, radar east: starboard
    (90.0, (-10.0, 0.0), 270.0),  # port side
])
def test_relative_azimuth_convention(heading, radar, expected):
    assert _aspect_deg(0.0, 0.0, heading, *radar) % 360 == pytest.approx(expected % 360, abs=1e-9)


def test_peaks_rcs_at_centres_halfwidths_and_far_away():
    rcs = PeaksRcs(-20.0, PAPER_PEAKS)
    assert rcs.dbsm_at([60, 180, 300]) == pytest.approx([13.01, 10.0, 13.01], abs=1e-9)
    assert rcs.dbsm_at([0, 120, 240, 90]) == pytest.approx([-20.0] * 4, abs=1e-9)
    # 2 deg full width at half maximum: 1 deg off centre the excess over the base halves.
    half = 10 * math.log10(0.01 + (10 ** 1.301 - 0.01) / 2)
    assert rcs.dbsm_at([59.0, 61.0]) == pytest.approx([half, half], abs=1e-9)


@pytest.mark.parametrize("shape, meaning, level", [
    ("lorentzian", "fwhm", 0.5), ("gaussian", "full_width_10db", 0.1),
    ("lorentzian", "full_width_10db", 0.1)])
def test_peak_width_meanings(shape, meaning, level):
    rcs = PeaksRcs(-20.0, (Peak(180, 10.0, 4.0),), shape, meaning)
    expected = 10 * math.log10(0.01 + (10.0 - 0.01) * level)
    assert rcs.dbsm_at([178.0, 182.0]) == pytest.approx([expected] * 2, abs=1e-9)


def test_gaussian_sigma_width():
    rcs = PeaksRcs(-20.0, (Peak(90, 0.0, 1.0),), "gaussian", "sigma")
    expected = 10 * math.log10(0.01 + (1.0 - 0.01) * math.exp(-0.5))
    assert rcs.dbsm_at([91.0])[0] == pytest.approx(expected, abs=2e-4)


def test_base_curve_harmonics_make_the_nose_quiet():
    rcs = PeaksRcs(-20.0, (), base_cos_db=(-5.0,), base_sin_db=(0.0, 1.0))
    assert rcs.dbsm_at([0.0, 180.0, 45.0]) == pytest.approx(
        [-25.0, -15.0, -20.0 - 5 * math.cos(math.pi / 4) + 1.0], abs=1e-9)


def test_table_rcs_is_a_periodic_cubic_spline():
    az = np.linspace(0, 360, 25)
    val = -20 + 6 * np.cos(np.radians(az)) + 2 * np.sin(np.radians(3 * az))
    val[-1] = val[0]
    table = TableRcs(az, val)
    query = np.linspace(0, 360, 2001)
    reference = CubicSpline(az, val, bc_type="periodic")(query)
    assert np.max(np.abs(table.dbsm_at(query) - reference)) < 1e-8
    left, right = table.dbsm_at([359.999, 0.001])
    assert left == pytest.approx(right, abs=1e-3)


def test_straight_level_flight_integrates_to_the_right_position():
    f = dynamics_function()
    v, heading = 200.0, math.radians(30)
    sol = solve_ivp(lambda t, s: np.asarray(f(s, [0.0, 0.0, 1.0])).ravel(), (0, 100),
                    [0, 0, 1000, v, heading, 0], rtol=1e-10, atol=1e-8)
    end = sol.y[:, -1]
    assert end[:3] == pytest.approx([v * 100 * math.cos(heading), v * 100 * math.sin(heading),
                                     1000.0], abs=1e-4)
    assert end[3] == pytest.approx(v)


def test_level_turn_is_a_circle_of_radius_v2_over_g_n():
    f = dynamics_function()
    v, n_y = 200.0, 2.0
    period = 2 * math.pi * v / (G0 * n_y)
    sol = solve_ivp(lambda t, s: np.asarray(f(s, [0.0, n_y, 1.0])).ravel(), (0, period),
                    [0, 0, 1000, v, 0, 0], rtol=1e-10, atol=1e-8, dense_output=True)
    radius = v**2 / (G0 * n_y)
    xs, ys = sol.sol(np.linspace(0, period, 400))[:2]
    assert sol.y[:2, -1] == pytest.approx([0.0, 0.0], abs=1e-3)
    assert np.hypot(xs, ys - radius) == pytest.approx(np.full(400, radius), rel=1e-6)


def test_fuel_polynomials_at_sea_level():
    fuel = FuelModel()
    v = 200.0
    expected_lb_per_h = 2.682e-2 * v**2 - 3.411 * v + 344.045
    rate = evaluate(fuel.function(), [0, 0, 0, v, 0, 0], [0, 0, 1])[0][0]
    assert rate == pytest.approx(expected_lb_per_h * 0.45359237 / 3600, rel=1e-12)
    assert FLOW_UNITS_TO_KG_PER_S["lb_per_h"] == pytest.approx(1.2599788e-4, rel=1e-7)


def test_fuel_turn_and_acceleration_factors():
    fuel = FuelModel()
    v, n_y, n_x = 180.0, 3.0, 1.0
    base = evaluate(fuel.function(), [0, 0, 0, v, 0, 0], [0, 0, 1])[0]
    turning = evaluate(fuel.function(), [0, 0, 0, v, 0, 0], [0, n_y, 1])[0]
    accel = evaluate(fuel.function(), [0, 0, 0, v, 0, 0], [n_x, 0, 1])[0]
    assert turning / base == pytest.approx(1 + 3.18 * G0 * n_y / v, abs=3.18 * 1e-4)
    assert accel / base == pytest.approx(1 + 0.05 * G0 * n_x)


def test_smooth_abs_error_bound():
    r = np.linspace(-1, 1, 20001)
    eps = 1e-4
    approx = np.array([float(smooth_abs(x, eps)) for x in r[::50]])
    err = np.abs(r[::50]) - approx
    assert err.min() >= 0.0 and err.max() <= eps
    assert float(smooth_abs(0.0, eps)) == 0.0


def test_vectorised_evaluation_matches_one_by_one():
    f = dynamics_function()
    rng = np.random.default_rng(0)
    states = rng.uniform([-1e4, -1e4, 100, 165, -3, -0.3], [1e4, 1e4, 5000, 232, 3, 0.3],
                         size=(200, 6)).T
    controls = rng.uniform(-2, 2, size=(3, 200))
    batch = evaluate(f, states, controls)[0]
    for k in (0, 57, 199):
        assert batch[:, k] == pytest.approx(np.asarray(f(states[:, k], controls[:, k])).ravel())


def test_a_pd_at_or_below_pfa_is_reached_only_at_infinite_range():
    # Swerling I: Pd = Pfa^(1/(1+SNR)) -> Pfa as SNR -> 0, so no finite range gives Pd <= Pfa;
    # just above Pfa the range is finite and large.
    r = Radar("r", 0, 0, 0, ref_range_m=50e3, ref_rcs_m2=1.0, ref_pd=0.5, pfa=1e-2)
    assert r.range_for_pd(1e-2, 1.0) == math.inf
    assert 50e3 < r.range_for_pd(0.011, 1.0) < math.inf
    assert r.range_for_pd(1.0, 1.0) == 0.0


def test_a_coarse_table_without_its_spike_stays_at_its_floor():
    from radarplan.physics.models.rcs import TableRcs, quiet_rcs

    # A 5 deg table, flat at -22 dBsm but for a -2 dBsm spike at 30 deg with -20.8 on
    # either side: a cubic spline through it rings below the floor beside the spike.
    # With the spike shaved off, what is left is the floor itself, -22 everywhere, not
    # the spline's dips (which, joined across the spike, made a band quieter than every
    # measured value where the table is loudest).
    az = np.arange(0.0, 361.0, 5.0)
    val = np.full(az.shape, -22.0)
    val[az == 30.0] = -2.0
    val[(az == 25.0) | (az == 35.0)] = -20.8
    table = TableRcs(az, val)
    fine = np.arange(0.0, 360.0, 0.25)
    assert table.dbsm_at(fine).min() < -22.5   # the ringing this is about
    assert np.max(np.abs(quiet_rcs(table).dbsm_at(fine) + 22.0)) < 0.05


def test_a_table_without_its_peaks_keeps_broad_lobes_and_shaves_narrow_spikes():
    from radarplan.physics.models.rcs import TableRcs, quiet_rcs
    from radarplan.planning.stages.profile import quiet_arcs

    # A broad lobe (sin^2, 10 dB at the beams, 180 deg wide) plus a narrow Gaussian spike
    # of +20 dB at 90 deg: the opening over 30 deg keeps the lobe and drops the spike.  An
    # opening never rises above the curve and flattens a lobe's top by its fall over half
    # the window: 10 sin^2(75 deg) is 0.67 dB below the beam (and the re-fitted spline
    # wiggles by under 0.1 dB).
    az = np.arange(0.0, 361.0, 1.0)
    lobe = -25.0 + 10.0 * np.sin(np.radians(az)) ** 2
    spike = 20.0 * np.exp(-0.5 * ((az - 90.0) / 1.5) ** 2)
    table = TableRcs(az, lobe + spike)
    quiet = quiet_rcs(table)
    fine = np.arange(0.0, 360.0, 0.5)
    truth = -25.0 + 10.0 * np.sin(np.radians(fine)) ** 2
    assert np.all(quiet.dbsm_at(fine) <= table.dbsm_at(fine) + 0.1)
    assert np.max(np.abs(quiet.dbsm_at(fine) - truth)) < 0.8
    assert table.dbsm_at([90.0])[0] - quiet.dbsm_at([90.0])[0] > 19.0
    # Only the spike is a peak: one quiet arc round everything else.
    arcs = quiet_arcs(table)
    assert len(arcs) == 1
    centre, half = arcs[0]
    assert math.degrees(centre) % 360.0 == pytest.approx(270.0, abs=1.0)
    assert math.degrees(half) == pytest.approx(180.0 - 5.0, abs=2.0)
