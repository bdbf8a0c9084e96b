"""The Python API: one scenario in any form, the same plan out; the commands' twins."""

import pytest
import yaml
from conftest import ROOT, SCENARIOS

import radarplan

SMALL = ROOT / "tests" / "data" / "small_crossing.yaml"


def test_a_path_text_mapping_or_scenario_plan_the_same():
    by_path = radarplan.solve(SMALL)
    text = SMALL.read_text()
    mapping = yaml.safe_load(text)
    scenario = radarplan.validate(SMALL)
    for same in (radarplan.solve(text), radarplan.solve(mapping), radarplan.solve(scenario)):
        assert same.won and same.plan.result.objective == by_path.plan.result.objective
    # Overrides apply to each form alike.
    shifted = radarplan.solve(mapping, {"route.end.x_km": 25.0})
    assert shifted.summary["flight"]["distance_km"] < by_path.summary["flight"]["distance_km"]


def test_bad_input_in_any_form_is_a_scenario_error_naming_the_field():
    mapping = yaml.safe_load(SMALL.read_text())
    mapping["game"] = {"p_low": 1.5}
    with pytest.raises(radarplan.ScenarioError) as err:
        radarplan.solve(mapping)
    assert "game.p_low" in str(err.value)
    with pytest.raises(radarplan.ScenarioError) as err:
        radarplan.solve(SMALL.read_text().replace("name: small-crossing", "name: [x]"))
    assert err.value.problems[0].line == 4      # located in the text given
    with pytest.raises(radarplan.ScenarioError, match="unknown preset"):
        radarplan.solve(SMALL, objective="quickest")
    # Text has no folder: it may name no files.
    ridge = (SCENARIOS / "terrain" / "ridge.yaml").read_text()
    with pytest.raises(radarplan.ScenarioError, match="names no files"):
        radarplan.validate(ridge)
    with pytest.raises(TypeError):
        radarplan.solve(42)


def test_a_loaded_scenario_with_files_of_its_own_plans_as_it_stands():
    # A Scenario read from a file keeps what it was read with: the ridge's, which names a
    # DEM, plans as its path does.
    ridge = SCENARIOS / "terrain" / "ridge.yaml"
    loaded = radarplan.validate(ridge)
    assert loaded.world.terrain is not None
    assert radarplan.solve(loaded).plan.result.objective == \
        radarplan.solve(ridge).plan.result.objective


def test_completion_sees_the_api():
    names = dir(radarplan)
    assert {"solve", "validate", "simulate", "ScenarioError", "PlanResult"} <= set(names)


def test_simulate_flies_the_mission_as_the_command_does():
    mission = radarplan.simulate(SCENARIOS / "popup_threat.yaml")
    assert mission.won and mission.replans
    assert mission.replans[0].at_s == pytest.approx(
        radarplan.validate(SCENARIOS / "popup_threat.yaml").threats[0].appears_at_s)
