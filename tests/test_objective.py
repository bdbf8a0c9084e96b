"""Objective terms by name, and the world's one API for what the radars see."""

import math

import numpy as np
import pytest
import yaml
from conftest import SCENARIOS

from radarplan.inputs import objective
from radarplan.inputs.loader import ScenarioError, load_scenario
from radarplan.inputs.objective import PRESETS, TERMS, Term, register
from radarplan.physics.models.radar import snr_for_pd, swerling1_pd
from radarplan.physics.world import build_world


def _with_objective(tmp_path, block):
    data = yaml.safe_load((SCENARIOS / "paper_scenario1.yaml").read_text())
    data["objective"] = block
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_weights_by_name_leave_other_terms_at_zero(tmp_path):
    s = load_scenario(_with_objective(tmp_path, {"weights": {"fuel": 2.0}}))
    assert s.objective.resolved() == {"fuel": 2.0, "stealth_pd": 0.0, "time": 0.0}


def test_presets_name_only_registered_terms():
    for weights in PRESETS.values():
        assert set(weights) <= set(TERMS)


def test_unknown_term_is_an_input_error_with_a_hint(tmp_path):
    with pytest.raises(ScenarioError) as exc:
        load_scenario(_with_objective(tmp_path, {"weights": {"tyme": 1.0}}))
    text = str(exc.value.problems[0])
    assert "objective.weights.tyme" in text and "did you mean 'time'" in text


def test_a_new_term_is_one_registration(tmp_path):
    # Registered once, the schema accepts its weight and every summary measures it.
    term = register(Term("altitude", "m", "mean altitude", cost=lambda e, q, role, refs: None,
                         measure=lambda flight: float(np.mean(flight.h))))
    try:
        s = load_scenario(_with_objective(tmp_path, {"weights": {"altitude": 1.0, "time": 1}}))
        assert s.objective.resolved()["altitude"] == 1.0

        class Flight:
            t = np.array([0.0, 10.0])
            h = np.array([100.0, 300.0])
            pd_network = np.zeros(2)
            fuel_kg = np.array([0.0, 1.5])
            phase_index = np.zeros(2, dtype=int)
            kinds = ("stealth",)

        assert objective.measure_all(Flight())[term.key] == 200.0
    finally:
        del TERMS["altitude"]


def test_mean_stealth_pd_by_hand():
    # Two stealth phases, Pd ramping 0 -> 0.2 (mean 0.1) and held at 0.05; an exposure
    # phase between them does not count: (0.1 + 0.05) / 2.
    class Flight:
        t = np.array([0.0, 10.0, 10.0, 20.0, 20.0, 30.0])
        pd_network = np.array([0.0, 0.2, 0.9, 0.9, 0.05, 0.05])
        phase_index = np.array([0, 0, 1, 1, 2, 2])
        kinds = ("stealth", "exposure", "stealth")

    assert objective.mean_stealth_pd(Flight()) == pytest.approx(0.075)


def test_world_answers_with_the_radar_equation():
    # Scenario 1: a -20 dBsm target at 35.82 km is seen with Pd 0.2 (the reference point).
    s = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    world = build_world(s)
    assert world.coverage_radius_m(0, 0.2, 0.01) == pytest.approx(35.82e3, rel=1e-9)
    # Aircraft 20 km south of R1 at 1 km altitude, any aspect at -20 dBsm:
    # SNR = SNR0 (R0 / R)^4 with R the slant range, Pd = Pfa^(1 / (1 + SNR)).
    x = np.array([[0.0], [20e3], [1000.0], [200.0], [0.0], [0.0]])
    r = math.sqrt(20e3**2 + 1000.0**2)
    snr = snr_for_pd(0.2, 1e-6) * (35.82e3 / r) ** 4
    assert world.pd_at_rcs(x, 0.01)[0, 0] == pytest.approx(swerling1_pd(snr, 1e-6), rel=1e-6)
    seen = world.detect(x)
    assert seen.pd.shape == (2, 1) and seen.pd_network.shape == (1,)
    # R1 lies due north (+y) of an aircraft heading east: 90 deg to port, so the
    # azimuth from the nose (positive to starboard) is -90 deg.
    assert seen.cos_az[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert seen.sin_az[0, 0] == pytest.approx(-1.0)
    both = 1 - (1 - seen.pd[0, 0]) * (1 - seen.pd[1, 0])
    assert seen.pd_network[0] == pytest.approx(both)


def test_radars_out_of_reach_stay_out_of_the_nlp():
    from radarplan.planning.stages.formulation import PRUNE_FRACTION, radars_in_reach, state_bounds
    s = load_scenario(SCENARIOS / "paper_scenario1.yaml")
    data = s.model_dump()
    # A third radar 3000 km east: its Pd at the loudest aspect, from the nearest corner of
    # the NLP's box, by the radar equation, is far below the floor.
    data["radars"].append({**data["radars"][0], "name": "FAR", "x_km": 3000.0, "y_km": 0.0})
    from radarplan.inputs.scenario import Scenario
    far = Scenario.model_validate(data)
    world = build_world(far)
    x_hi = state_bounds(far)["x"][1]
    loud = 10 ** (13.01 / 10)
    d2 = (3000e3 - x_hi) ** 2 + 100.0 ** 2   # nearest point: the box edge, 100 m up
    snr = snr_for_pd(0.2, 1e-6) * (35.82e3**2 / d2) ** 2 * loud / 0.01
    assert swerling1_pd(snr, 1e-6) < PRUNE_FRACTION * 0.2
    assert radars_in_reach(far, world) == frozenset({0, 1})
    x = np.array([[0.0], [0.0], [1000.0], [200.0], [0.0], [0.0]])
    full, pruned = world.detect(x), world.detect(x, active=frozenset({0, 1}))
    assert pruned.pd[2, 0] == 0.0 and full.pd[2, 0] > 0.0
    assert pruned.pd_network[0] == pytest.approx(full.pd_network[0], abs=1e-6)


def test_the_objective_measured_on_a_flight_is_each_term_over_its_normaliser():
    # 100 s, 4 kg, one stealth phase at Pd 0.05 throughout; normalisers 50 s, 8 kg, p 0.1:
    # 2 x 100/50 + 1 x 0.05/0.1 + 3 x 4/8 by hand.
    class Flight:
        t = np.array([0.0, 100.0])
        pd_network = np.array([0.05, 0.05])
        fuel_kg = np.array([0.0, 4.0])
        phase_index = np.zeros(2, dtype=int)
        kinds = ("stealth",)

    class Refs:
        time_s, fuel_kg, p = 50.0, 8.0, 0.1

    value = objective.flown_value({"time": 2.0, "stealth_pd": 1.0, "fuel": 3.0}, Flight(), Refs())
    assert value == pytest.approx(4.0 + 0.5 + 1.5)
    assert objective.flown_value({"time": 0.0, "fuel": 1.0}, Flight(), Refs()) == 0.5


def test_each_terms_rate_per_second_adds_up_to_its_measure_on_a_steady_flight():
    # T seconds at a steady fuel flow and stealthy Pd, with the Pd averaged over T: the
    # corridor search's rate times T must be what the summary measures (normalised).
    from types import SimpleNamespace

    T, flow, pd = 640.0, 0.21, 0.07
    refs = SimpleNamespace(time_s=500.0, fuel_kg=90.0, p=0.2)
    t = np.linspace(0.0, T, 65)
    flight = SimpleNamespace(t=t, pd_network=np.full_like(t, pd), fuel_kg=flow * t,
                             phase_index=np.zeros(t.size, dtype=int), kinds=["stealth"])
    here = SimpleNamespace(fuel_flow_kgps=flow, pd=pd)
    by_hand = {"time": T / 500.0, "fuel": flow * T / 90.0, "stealth_pd": pd / 0.2}
    for name, term in TERMS.items():
        if term.rate is None:
            continue
        weights = {n: float(n == name) for n in TERMS}
        assert objective.rate_per_second(weights, here, refs, T) * T == \
            pytest.approx(objective.flown_value(weights, flight, refs), rel=1e-12)
        assert objective.flown_value(weights, flight, refs) == pytest.approx(by_hand[name])
