"""The robustness corpus: generated the same way every time, and its own grid bound right."""

import math
import sys

import numpy as np
import pytest
from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import corpus  # noqa: E402


def test_the_generator_is_deterministic_and_valid(tmp_path):
    from radarplan.loader import load_scenario
    corpus.main(["--count", "11", "--only-write", "--out", str(tmp_path / "a")])
    corpus.main(["--count", "11", "--only-write", "--out", str(tmp_path / "b")])
    a = sorted((tmp_path / "a" / "scenarios").iterdir())
    b = sorted((tmp_path / "b" / "scenarios").iterdir())
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    kinds = {p.stem.split("-", 2)[2] for p in a if p.suffix == ".yaml"}
    assert len(kinds) == 11
    for p in a:
        if p.suffix == ".yaml":
            load_scenario(p)   # every generated scenario is valid input


def test_grid_bound_goes_round_a_disc_by_tangent_arc_tangent():
    # One radar on the route's midpoint; at the 6000 m ceiling its quiet-aspect (-20 dBsm)
    # p_low coverage is a disc of radius sqrt(R^2 - h^2) with R its 30 km reference range.
    # Around it from 100 km either side: 2 sqrt(d^2 - r^2) + r (pi - 2 acos(r / d)).
    scenario = {"radars": [{"name": "R", "x_km": 0, "y_km": 0,
                            "detection": {"range_km": 30.0, "rcs_dbsm": -20, "pd": 0.2}}],
                "route": {"start": {"x_km": -100, "y_km": 0}, "end": {"x_km": 100, "y_km": 0}}}
    r, d = math.sqrt(30.0**2 - 6.0**2), 100.0
    exact = 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))
    bound = corpus.grid_bound_km(scenario, None, cell_km=0.5)
    # 16 directions and cell centres: a grid route runs a few per cent over the continuum.
    assert bound == pytest.approx(exact, rel=0.04)
    assert bound > 200.0   # the straight line is covered


def test_grid_bound_is_none_when_a_point_sits_in_coverage():
    scenario = {"radars": [{"name": "R", "x_km": 0, "y_km": 5,
                            "detection": {"range_km": 30.0, "rcs_dbsm": -20, "pd": 0.2}}],
                "route": {"start": {"x_km": -100, "y_km": 0}, "end": {"x_km": 0, "y_km": 0}}}
    assert corpus.grid_bound_km(scenario, None) is None
    assert np.isfinite(corpus.grid_bound_km({**scenario, "radars": []}, None))
