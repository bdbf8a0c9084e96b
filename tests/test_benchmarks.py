"""The benchmark script keeps working (its numbers are not asserted: machines are noisy)."""

import runpy

from conftest import ROOT


def test_benchmark_smoke_run():
    bench = runpy.run_path(str(ROOT / "benchmarks" / "run.py"))
    results = bench["main"](["--smoke"])
    e2e = results["end_to_end"][0]
    assert e2e["last_run"]["verdict"] == "won"
    assert e2e["total_s"]["median"] >= e2e["ipopt_s"]["median"] > 0
    case = results["scaling"]["by_radars"][0]
    assert case["iterations"] > 0 and case["peak_rss_mb"] > 0
    variants = {a["variant"]: a for a in results["ablations"]}
    assert set(variants) == {"assembled derivatives, MX (shipped)",
                             "CasADi AD of the whole NLP, SX (before)"}
    # The same NLP whichever way its derivatives are built: the same iterates.
    assert len({a["iterations"] for a in variants.values()}) == 1
    # A sweep whose plans share a solver cache re-uses built NLPs and plans the same.
    fresh, shared = results["reuse"]["fresh"], results["reuse"]["shared"]
    assert not any(p["reused"] for p in fresh["points"])
    assert any(p["reused"] for p in shared["points"][1:])
    assert results["reuse"]["max_objective_gap"] < 1e-6
