"""Random mutations of a valid scenario validate or fail with one-line errors, never a crash."""

import copy
import re
import tempfile
from pathlib import Path

import yaml
from conftest import SCENARIOS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from radarplan.inputs.loader import ScenarioError, load_scenario
from radarplan.physics.world import build_world, leg_lengths_km, pd_half_ranges_km

BASE = yaml.safe_load((SCENARIOS / "paper_scenario2.yaml").read_text())
LINE = re.compile(r"^[^:\n]+(:\d+:\d+)?: ([^:\n]+: )?.+$")

junk = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=4), st.integers(),
                                                          max_size=2))


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, (*prefix, i))


ALL_PATHS = [p for p in _paths(BASE) if p]


def _mutate(data, path, action, value):
    parent = data
    for part in path[:-1]:
        parent = parent[part]
    key = path[-1]
    if action == "delete":
        del parent[key]
    elif action == "replace":
        parent[key] = value
    elif action == "insert" and isinstance(parent, dict):
        parent[f"{key}_extra"] = value
    elif isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
        parent[key] = -parent[key] if action == "negate" else parent[key] * 1000


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(ALL_PATHS),
                          st.sampled_from(["delete", "replace", "insert", "negate", "scale"]),
                          junk), min_size=1, max_size=3))
def test_mutations_validate_or_fail_cleanly(mutations):
    data = copy.deepcopy(BASE)
    for path, action, value in mutations:
        try:
            _mutate(data, path, action, value)
        except (KeyError, IndexError, TypeError):
            continue  # the path no longer exists after an earlier mutation
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "mutant.yaml"
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        try:
            scenario = load_scenario(path)
        except ScenarioError as exc:
            assert exc.problems
            for problem in exc.problems:
                text = str(problem)
                assert "\n" not in text and LINE.match(text), text
            return
    world = build_world(scenario)
    for k in range(len(world.radars)):
        assert all(r > 0 for r in pd_half_ranges_km(world, k))
    assert all(length > 0 for _, _, length in leg_lengths_km(scenario))
