"""A candidate schedule solved by continuation, from its reshaped guess to the full rules.

First the path that respects every quiet sector with the schedule's timing held near the
guess (Pd left free), then the full radar rules from there; a candidate whose sectors step
fails is given up (the full rules hold the sectors too).  If the full solve fails,
relaxed p_low levels, loosest first, re-solve the full solve's NLP with other bounds (no
new build) until one fails, and the full rules are tried again from the last relaxed plan
that converged (when none did, that try would repeat the first: it is skipped).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from radarplan.planning import ocp
from radarplan.planning.stages.formulation import PD_LIMIT, stealth_pd_bound

WINDOW_S = 10.0  # the sectors step holds each phase's end within this of the schedule's


def continue_to_full_rules(build: Callable[..., ocp.Problem], solve, guess, ends: list[float],
                           p_low: float, note: Callable[[str], None],
                           meets_rules: Callable[[ocp.Result], bool] | None = None):
    """(full solve result, steps taken), or (the failed result, steps) when it fails.

    ``build(**overrides)`` makes the candidate's problem (``p_low`` and ``end_windows``
    overridable); ``solve(problem, guess, label, **kw)`` solves one step;
    ``meets_rules(result)`` says whether a sectors-step plan already keeps every Pd
    limit with no end window binding: then it is the full problem's optimum too (the
    constraints the full step adds are inactive there) and the full step is skipped.
    """
    windows = [(e - WINDOW_S, e + WINDOW_S) for e in ends]
    windows[-1] = (0.0, np.inf)
    steps = []
    # The quiet-sector step is a problem of its own: the same NLP with the Pd rows left
    # unbounded took 3x the iterations on Scenario 1 (185 against 66).
    # Rough: its plan only starts the full solve, which finishes the objective (a generated spiky table's
    # sectors step took 440 iterations, 64 s, to take its objective from 1 % above its
    # optimum to it).
    shaped = solve(build(p_low=1.0, end_windows=windows), guess, "sectors", rough=True)
    if not shaped.success:
        # The full rules hold the sectors too: on the corpus (40 scenarios, two runs) no
        # plan ever came from a candidate whose sectors step failed, and the full solve
        # and relaxed steps tried after it took up to 150 s the next candidate could use.
        return shaped, steps
    guess = shaped
    steps.append("quiet sectors with the schedule's timing held")
    if meets_rules is not None and shaped.status == ocp.Status.CONVERGED and \
            _windows_free(shaped, windows) and meets_rules(shaped):
        steps.append("full rules already met: full solve skipped")
        return shaped, steps
    problem = build()
    # From the sectors plan, an optimum of a neighbouring problem, IPOPT's warm start
    # (small bound pushes, small initial barrier) cut Scenario 1's full solve from 83 to
    # 30 iterations, to the same optimum.
    full = solve(problem, guess, "full solve", warm_start=True)
    has_pd = any(c.name == PD_LIMIT for ph in problem.phases for c in ph.path)
    if not full.success and has_pd:
        note("full solve failed; relaxing p_low and tightening again")
        start = guess
        for level in (min(0.5, 2.5 * p_low), 1.5 * p_low):
            relaxed = solve(problem, guess, f"relaxed p_low {level:.2g}", reuse=full,
                            bounds=ocp.Bounds(path={PD_LIMIT: (-np.inf,
                                                                 stealth_pd_bound(level))}))
            if not relaxed.success:
                # The next level is tighter, from the same start: a harder problem
                # (a generated closed fence: 0.5 stalled after 38 s, then 0.3 ran 37 s to the budget's end).
                break
            guess = relaxed
            steps.append(f"p_low relaxed to {level:.2g}")
        # From the sectors plan again, the same NLP retraced the failed run to its
        # iteration (a generated no-quiet-sector table: 295 iterations both times, 19 s).
        if guess is not start:
            full = solve(problem, guess, "full solve", reuse=full)
    if full.success:
        steps.append(f"p_low {p_low:g}")
    return full, steps


def _windows_free(result: ocp.Result, windows: list[tuple[float, float]],
                  slack_s: float = 1e-3) -> bool:
    """No phase ends on an edge of its end-time window."""
    return all(lo + slack_s < ph.tf < hi - slack_s
               for ph, (lo, hi) in zip(result.phases, windows, strict=True))
