"""The planning budget: the clock of one run (its shares and reserve), and the watch that
stops a solve that stalls or has settled."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np


class Budget:
    """The wall-clock budget of one planning run: what is left of it, and of the share
    the current corridor may use."""

    def __init__(self, total_s: float):
        self.total_s = total_s
        self.started = time.perf_counter()
        # The end (perf_counter) of the share of the budget the current corridor may use.
        self.share_ends: float | None = None
        self.reserved_s = 0.0   # kept back for a stage still to come

    @property
    def has_share(self) -> bool:
        return self.share_ends is not None

    def spent_s(self) -> float:
        return time.perf_counter() - self.started

    def resume(self, spent_s: float, reserved_s: float, share_s: float | None,
               fraction: float) -> None:
        """Go on with a budget of which ``spent_s`` is spent elsewhere (a worker's
        parent), its reserve, what was left of its share, then ``fraction`` of the rest."""
        self.started -= spent_s
        self.reserved_s = reserved_s
        if share_s is not None:
            self.share_ends = time.perf_counter() + share_s
        if fraction < 1.0:
            self.share_ends = time.perf_counter() + fraction * max(self.remaining_s(), 0.0)

    @contextmanager
    def limited(self, fraction: float):
        """Within it, the stages may use ``fraction`` of what is left now."""
        outer = self.share_ends
        self.share_ends = time.perf_counter() + fraction * max(self.remaining_s(), 0.0)
        try:
            yield
        finally:
            self.share_ends = outer

    def reserve(self, seconds: float) -> None:
        """Keep ``seconds`` of the budget back from the stages from now on (0: none)."""
        self.reserved_s = seconds

    def remaining_s(self) -> float:
        return min(self.left_s())

    def left_s(self) -> tuple[float, float]:
        """(left of the whole run's budget, left of the share: inf without one)."""
        now = time.perf_counter()
        share = np.inf if self.share_ends is None else self.share_ends - now
        return self.total_s - self.reserved_s - (now - self.started), share

    def name(self) -> str:
        """The budget that runs out first: the whole run's or the corridor's share."""
        run, share = self.left_s()
        if share < run:
            return "this corridor's share of the planning budget"
        return f"planning budget {self.total_s:g} s"

    def share(self, fraction: float) -> None:
        """From now on, until ``share(1)``, the stages may use ``fraction`` of what is left."""
        self.share_ends = None
        if fraction < 1.0:
            self.share_ends = time.perf_counter() + fraction * max(self.remaining_s(), 0.0)


@dataclass(frozen=True)
class Settling:
    """When a feasible run counts as settled: after ``iterations``, at least half of the
    last ``window`` feasible to ``feasible``, their objectives within ``change`` of its
    size."""

    iterations: int
    window: int
    feasible: float
    change: float


class StallWatch:
    """Stops an IPOPT run that makes no progress.  By count: after WARMUP iterations, when
    the best constraint violation of the last WINDOW iterations is no better than half the
    best before them, while still above FEASIBLE.  By time: when the last SLOW_RUN
    iterations took, at the median, over SLOW_FACTOR times the median of the run's first
    ones (and over SLOW_MIN_S) without halving the violation, as MUMPS does when the KKT
    system turns nearly singular (a 470 km loop went from 0.1 s to 8 s per iteration; a
    table-RCS run alternated 1 s and 14 s iterations, which a bound on every one of them
    missed).  Such runs were seen to go on for minutes and still fail; the continuation
    moves on instead.

    A run that has *settled* is stopped too, and its iterate taken (``settled``): after
    ``FINAL.iterations``, the current one feasible to ``FINAL.feasible`` (IPOPT's own
    constr_viol_tol) and at least half of the last ``FINAL.window`` as well, their
    objective spread under ``FINAL.change`` of its size.  A fence took 1489 iterations
    (158 s) to converge to within 1e-8 of where it stood at iteration 350, the violation
    cycling between 5e-5 and 7e-3 all along.  A ``rough`` watch (a step whose plan only
    starts the next one) settles by ``ROUGH``, sooner and looser: the next step finishes
    its objective."""

    WARMUP, WINDOW, FEASIBLE = 150, 100, 1e-3
    SLOW_RUN, SLOW_FACTOR, SLOW_MIN_S, BASELINE = 5, 20.0, 2.0, 30
    PACE = 3
    FINAL = Settling(iterations=200, window=100, feasible=1e-4, change=1e-6)
    ROUGH = Settling(iterations=60, window=40, feasible=1e-3, change=2e-3)

    def __init__(self, clock=time.perf_counter, rough: bool = False):
        self.settling = self.ROUGH if rough else self.FINAL
        self.clock, self.last = clock, clock()
        self.history: list[float] = []
        self.steps: list[float] = []     # wall time of each iteration
        self.objectives: list[float | None] = []
        self.before = float("inf")       # best violation before the current window
        self.fired, self.why, self.settled = False, "", False

    def stalled(self, info: dict) -> bool:
        now = self.clock()
        self.steps.append(now - self.last)
        self.last = now
        self.history.append(float(info.get("infeasibility", 0.0)))
        self.objectives.append(info.get("objective"))
        n = len(self.history)
        if n > self.WINDOW:
            self.before = min(self.before, self.history[n - self.WINDOW - 1])
        if n >= self.settling.iterations and self._settled():
            # Not ``fired``: a settled run is not a stalled one.
            self.settled = True
            self.why = (f"settled: objective within {self.settling.change:g} of its size "
                        f"over {self.settling.window} iterations")
            return True
        if self.history[-1] <= self.FEASIBLE:
            return False
        if n >= self.WARMUP:
            recent = min(self.history[n - self.WINDOW:])
            # Feasible iterates in the window: IPOPT is at work on the objective, whatever
            # the violation does from one iteration to the next.
            if recent > max(0.5 * self.before, self.FEASIBLE):
                return self._fire(f"no progress in {self.WINDOW} iterations (violation "
                                  f"{recent:.1e}, best before {self.before:.1e})", info)
        if n > self.BASELINE + self.SLOW_RUN:
            typical = float(np.median(self.steps[1:self.BASELINE]))
            slow = float(np.median(self.steps[-self.SLOW_RUN:]))
            earlier = min(self.history[:-self.SLOW_RUN])
            if slow > max(self.SLOW_FACTOR * typical, self.SLOW_MIN_S) and \
                    min(self.history[-self.SLOW_RUN:]) > max(0.5 * earlier, self.FEASIBLE):
                return self._fire(f"iterations slowed to {slow:.1f} s at the median (from "
                                  f"{typical:.2f} s) with no progress", info)
        return False

    def _settled(self) -> bool:
        rule = self.settling
        if self.history[-1] > rule.feasible or self.objectives[-1] is None:
            return False
        window = zip(self.history[-rule.window:], self.objectives[-rule.window:], strict=True)
        feasible = [f for v, f in window if v <= rule.feasible]
        if 2 * len(feasible) < rule.window:
            return False
        return max(feasible) - min(feasible) <= rule.change * max(1.0, abs(feasible[-1]))

    def next_step_s(self) -> float:
        """What the next iteration may take: the longest of the last PACE ones (the first,
        which holds the NLP's build, left out)."""
        return max(self.steps[max(1, len(self.steps) - self.PACE):], default=0.0)

    def _fire(self, why: str, info: dict) -> bool:
        self.fired, self.why = True, f"{why}: {info.get('worst', '')}"
        return True


__all__ = ["Budget", "Settling", "StallWatch"]
