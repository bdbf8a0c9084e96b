"""The same scenario and options give the same plan on a quiet and on a busy machine:
the budget that cuts the search short counts work, not the clock."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

from radarplan.app import api

SMALL = Path(__file__).resolve().parent / "data" / "small_crossing.yaml"
# Every candidate tried (3), and a counted budget that runs out inside the second one's
# full solve: a wall-clock budget would cut it at another iteration under load.
CUT_SHORT = ["solver.candidate_search=all", "solver.schedule_candidates=3",
             "solver.planning_budget_s=2.2"]


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


def _run() -> tuple:
    plan = api.solve(SMALL, CUT_SHORT).plan
    return (plan.result.objective, plan.verdict.label, plan.work_s,
            [(s.name, s.iterations, s.status) for s in plan.stages])


def test_a_budget_cut_short_gives_the_same_plan_to_the_last_digit_under_load():
    quiet = _run()
    context = multiprocessing.get_context("spawn")
    stop = context.Event()
    # Two busy processes: on a two-core machine, every core is shared with the planner.
    burners = [context.Process(target=_spin, args=(stop,)) for _ in range(2)]
    for b in burners:
        b.start()
    try:
        busy = _run()
    finally:
        stop.set()
        for b in burners:
            b.join()
    assert busy == quiet
    objective, verdict, work_s, stages = quiet
    # Spent to the budget, and past it by at most one small iteration (the one that
    # found it spent).
    assert verdict == "won" and 2.0 < work_s < 2.2 * 1.02
    # The budget did decide: a solve was cut by it, and not every candidate was solved.
    assert any(status == "time_limit" for _, _, status in stages)
