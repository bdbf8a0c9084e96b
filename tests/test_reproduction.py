"""The paper's qualitative claims, on the reproduced runs (slow: `make reproduce`).

Exposures, the stealth-phase Pd and the route are recomputed from each trajectory CSV
with textbook formulas (numpy atan2, Swerling I, network Pd), not taken from the summary.
"""

import math

import numpy as np
import pytest
from conftest import SCENARIOS, read_columns
from typer.testing import CliRunner

from radarplan.app.cli import app
from radarplan.physics.models.rcs import Peak, PeaksRcs

pytestmark = pytest.mark.slow
runner = CliRunner()
S1 = SCENARIOS / "paper_scenario1.yaml"
S2 = SCENARIOS / "paper_scenario2.yaml"
PAPER_PEAKS = PeaksRcs(-20.0, (Peak(60, 13.01, 2), Peak(180, 10, 2), Peak(300, 13.01, 2)))
S1_RADARS = [(0.0, 40e3, 35.82e3, -20.0), (0.0, -40e3, 35.82e3, -20.0)]  # x, y, R0, sigma0 dBsm
# Table 2 as paper_scenario2.yaml reads it: detecting range at 0 dBsm (Pd 0.2).
S2_RADARS = [(136e3, 192e3, 268e3, 0.0), (280e3, 160e3, 225e3, 0.0), (240e3, 120e3, 120e3, 0.0),
             (120e3, 136e3, 120e3, 0.0), (264e3, 256e3, 52e3, 0.0), (184e3, 304e3, 52e3, 0.0)]


def network_pd(c, radars, pfa=1e-6, pd_ref=0.2, rcs_dbsm_at=PAPER_PEAKS.dbsm_at):
    """Swerling I, radar equation with slant range, 1 - prod(1 - Pd_i)."""
    x, y = c["x_km"].astype(float) * 1e3, c["y_km"].astype(float) * 1e3
    h, heading = c["h_m"].astype(float), np.radians(c["heading_deg"].astype(float))
    snr0 = math.log(pfa) / math.log(pd_ref) - 1.0
    miss = np.ones_like(x)
    for rx, ry, r0, s0 in radars:
        azimuth = np.degrees(heading - np.arctan2(ry - y, rx - x)) % 360.0
        sigma = 10 ** ((rcs_dbsm_at(azimuth) - s0) / 10)
        r2 = (x - rx) ** 2 + (y - ry) ** 2 + h**2
        miss *= 1.0 - np.exp(math.log(pfa) / (1.0 + snr0 * (r0**2 / r2) ** 2 * sigma))
    return 1.0 - miss


def exposures(t, pd, level=0.2, t_loss=60.0):
    """Radar tracks: stretches above ``level``, merged across gaps shorter than t_loss."""
    above = np.concatenate([[False], pd > level, [False]])
    edges = np.flatnonzero(np.diff(above.astype(int)))
    tracks = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        start, end = t[a], t[min(b, t.size - 1)]
        if tracks and start - tracks[-1][1] < t_loss:
            tracks[-1] = (tracks[-1][0], end)
        else:
            tracks.append((start, end))
    return tracks


def flown(c, radars=S1_RADARS):
    t = c["time_s"].astype(float)
    x, y = c["x_km"].astype(float), c["y_km"].astype(float)
    pd = network_pd(c, radars)
    stealth = c["phase_kind"] == "stealth"
    dt = np.gradient(t)
    return {"t": t, "pd": pd, "time_s": t[-1] - t[0],
            "distance_km": float(np.sum(np.hypot(np.diff(x), np.diff(y)))),
            "fuel_kg": float(c["fuel_kg"].astype(float)[-1]),
            "mean_stealth_pd": float(np.sum(pd[stealth] * dt[stealth]) / np.sum(dt[stealth]))
            if stealth.any() else float(np.mean(pd)),
            "longest_exposure_s": max((b - a for a, b in exposures(t, pd)), default=0.0)}


def _run(tmp, name, scenario, *args):
    out = tmp / name
    result = runner.invoke(app, ["solve", str(scenario), "-o", str(out), "--quiet", "--no-plots",
                                 *args])
    csv_path = out / "trajectory.csv"
    return result.exit_code, (read_columns(csv_path) if csv_path.exists() else None)


@pytest.fixture(scope="module")
def scenario1(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("s1")
    return {"a": _run(tmp, "a", S1),
            "b": _run(tmp, "b", S1, "--objective", "min_fuel", "--no-radar-rules"),
            "c": _run(tmp, "c", S1, "--objective", "min_detection")}


def test_b_min_fuel_without_the_rules_loses_with_a_long_exposure(scenario1):
    code, c = scenario1["b"]
    assert code == 3
    assert flown(c)["longest_exposure_s"] > 15.0


# Not reproduced (docs/reproduction.md): with the min_detection preset's time weight, (c)
# flies faster than (a) and its stealth-phase Pd comes out no lower.  Strict, so a fix shows.
C_OPEN = pytest.mark.xfail(reason="(c) differs from the paper's (docs/reproduction.md)",
                           strict=True)


@pytest.mark.parametrize("run", ["a", "c"])
def test_a_and_c_win(scenario1, run):
    code, c = scenario1[run]
    assert code == 0
    assert flown(c)["longest_exposure_s"] <= 15.0 + 0.2


@C_OPEN
def test_c_has_the_lowest_mean_stealth_pd(scenario1):
    mean = {k: flown(scenario1[k][1])["mean_stealth_pd"] for k in "abc"}
    assert mean["c"] < mean["a"] and mean["c"] < mean["b"]


@C_OPEN
def test_a_is_faster_and_burns_less_fuel_than_c(scenario1):
    a, c = flown(scenario1["a"][1]), flown(scenario1["c"][1])
    assert a["time_s"] < c["time_s"]
    assert a["fuel_kg"] < c["fuel_kg"]


def test_scenario2_wins_and_visits_t1_then_t2(tmp_path):
    code, c = _run(tmp_path, "s2", S2, "--candidates", "1", "--set", "solver.max_wall_time_s=300",
                   "--set", "solver.planning_budget_s=900")
    assert code == 0
    x, y = c["x_km"].astype(float), c["y_km"].astype(float)
    near_t1 = np.flatnonzero(np.hypot(x - 248, y - 272) < 0.5)
    near_t2 = np.flatnonzero(np.hypot(x - 168, y - 320) < 0.5)
    assert near_t1.size and near_t2.size and near_t1[0] < near_t2[0]
    f = flown(c, S2_RADARS)
    assert f["longest_exposure_s"] <= 15.0 + 0.2
    assert f["mean_stealth_pd"] < 0.2


def test_scenario2_middle_is_covered_at_the_quiet_aspect():
    # docs/reproduction.md: why the plan goes round.  At -20 dBsm R1 and R2 reach
    # 268 * 0.01**0.25 = 84.8 km and 225 * 0.01**0.25 = 71.2 km, together more than their
    # 147.5 km separation, so no point of the segment between them is under p_low.
    s = np.linspace(0.0, 1.0, 201)
    c = {"x_km": 136 + s * (280 - 136), "y_km": 192 + s * (160 - 192), "h_m": np.full(s.size, 1000.0),
         "heading_deg": np.full(s.size, 0.0)}
    flat = network_pd(c, S2_RADARS, rcs_dbsm_at=lambda az: np.full_like(az, -20.0))  # no peaks
    assert flat.min() > 0.2

