"""The planning budget, counted in work: every IPOPT iteration is charged what an
iteration of its size takes on the reference machine (``iteration_cost_s``), so a run
spends its budget the same way on any machine and under any load.  Wall time is only the
safety net (``Budget.wall_net_s``) that stops a run gone on far too long, and says so.
Also the watch that stops a solve that stalls or has settled, by iteration count."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

# The reference machine's cost of one IPOPT iteration, a power of the non-zeros of the
# KKT matrix MUMPS factorises (its fill-in grows faster than they do): a least-squares fit
# of IPOPT's own clock over the 1 066 iterations of the paper's two scenarios' and two
# designed scenarios' NLPs, 35k-368k non-zeros: the total within 1 %, each NLP's count
# within 0.81-1.67 of its measured time (docs/performance.md, "The work clock").
REFERENCE_ITERATION_S = 0.092
REFERENCE_NONZEROS = 100_000
NONZERO_EXPONENT = 1.24
# The wall-clock net, as a multiple of the budget: a machine this much slower than the
# reference (or this loaded) still plans as the reference does; past it the run stops,
# and its result says so (``stopped_by: wall_clock``).  Never under WALL_NET_MIN_S more
# than the budget: the NLP builds and the verifier's re-simulations, which are not
# counted, take seconds to tens of seconds whatever the budget.
WALL_NET_FACTOR = 4.0
WALL_NET_MIN_S = 60.0


def wall_net(budget_s: float) -> float:
    """The wall time after which a run with a counted budget of ``budget_s`` is stopped."""
    return max(WALL_NET_FACTOR * budget_s, budget_s + WALL_NET_MIN_S)


def iteration_cost_s(kkt_nonzeros: int) -> float:
    """What one IPOPT iteration on a KKT matrix of ``kkt_nonzeros`` is charged."""
    return REFERENCE_ITERATION_S * (kkt_nonzeros / REFERENCE_NONZEROS) ** NONZERO_EXPONENT


class Budget:
    """The counted budget of one planning run (reference seconds): what is spent, what is
    left of it and of the share the current corridor may use, what is kept back; and the
    wall-clock net."""

    def __init__(self, total_s: float, wall_net_s: float | None = None):
        self.total_s = total_s
        self.spent = 0.0
        # The counted spend at which the current corridor's share ends (None: no share).
        self.share_ends: float | None = None
        self.reserved_s = 0.0   # kept back for a stage still to come
        self.wall_net_s = wall_net(total_s) if wall_net_s is None else wall_net_s
        self.wall_started = time.perf_counter()
        self.wall_fired = False

    @property
    def has_share(self) -> bool:
        return self.share_ends is not None

    def charge(self, seconds: float) -> None:
        self.spent += seconds

    def spent_s(self) -> float:
        return self.spent

    def wall_left_s(self) -> float:
        """What is left of the wall-clock net; noted once it is gone."""
        left = self.wall_net_s - (time.perf_counter() - self.wall_started)
        if left <= 0:
            self.wall_fired = True
        return left

    def resume(self, spent_s: float, reserved_s: float, share_s: float | None,
               fraction: float, wall_left_s: float) -> None:
        """Go on with a budget of which ``spent_s`` is spent elsewhere (a worker's
        parent), its reserve, what was left of its share, then ``fraction`` of the rest;
        the parent's wall net as it stood."""
        self.spent = spent_s
        self.reserved_s = reserved_s
        self.wall_net_s = wall_left_s
        self.wall_started = time.perf_counter()
        if share_s is not None:
            self.share_ends = spent_s + share_s
        if fraction < 1.0:
            self.share_ends = self._share_end(fraction)

    def _share_end(self, fraction: float) -> float:
        """The counted spend at which ``fraction`` of what is left now is used up."""
        return self.spent + fraction * max(self.remaining_s(), 0.0)

    def beside(self, started_at_s: float, work_s: float) -> None:
        """Work done in another process beside this one's since ``started_at_s``: the
        run has waited for it as long as it is longer than this one's own since then."""
        self.spent = max(self.spent, started_at_s + work_s)

    @contextmanager
    def limited(self, fraction: float):
        """Within it, the stages may use ``fraction`` of what is left now."""
        outer = self.share_ends
        self.share_ends = self._share_end(fraction)
        try:
            yield
        finally:
            self.share_ends = outer

    def reserve(self, seconds: float) -> None:
        """Keep ``seconds`` of the budget back from the stages from now on (0: none)."""
        self.reserved_s = seconds

    def remaining_s(self) -> float:
        if self.wall_left_s() <= 0:
            return 0.0
        return min(self.left_s())

    def left_s(self) -> tuple[float, float]:
        """(left of the whole run's budget, left of the share: inf without one)."""
        share = float("inf") if self.share_ends is None else self.share_ends - self.spent
        return self.total_s - self.reserved_s - self.spent, share

    def name(self) -> str:
        """The budget that runs out first: the wall net, the corridor's share or the run's."""
        if self.wall_fired:
            return f"wall-clock net {self.wall_net_s:.0f} s"
        run, share = self.left_s()
        if share < run:
            return "this corridor's share of the planning budget"
        return f"planning budget {self.total_s:g} s"

    def allow(self, seconds: float) -> None:
        """From now on, until ``share(1)``, the stages may use ``seconds`` more."""
        self.share_ends = self.spent + seconds

    def share(self, fraction: float) -> None:
        """From now on, until ``share(1)``, the stages may use ``fraction`` of what is left."""
        self.share_ends = None
        if fraction < 1.0:
            self.share_ends = self._share_end(fraction)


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
    """Stops an IPOPT run that makes no progress: after WARMUP iterations, when the best
    constraint violation of the last WINDOW iterations is no better than half the best
    before them, while still above FEASIBLE.  Such runs were seen to go on for minutes and
    still fail; the continuation moves on instead.  (It counts iterations only: a run whose
    iterations slow down, as MUMPS's do when the KKT system turns nearly singular, is
    charged by size, not by the clock, and the wall net bounds it.)

    A run that has *settled* is stopped too, and its iterate taken (``settled``): after
    ``FINAL.iterations``, the current one feasible to ``FINAL.feasible`` (IPOPT's own
    constr_viol_tol) and at least half of the last ``FINAL.window`` as well, their
    objective spread under ``FINAL.change`` of its size.  A fence took 1489 iterations
    (158 s) to converge to within 1e-8 of where it stood at iteration 350, the violation
    cycling between 5e-5 and 7e-3 all along.  A ``rough`` watch (a step whose plan only
    starts the next one) settles by ``ROUGH``, sooner and looser: the next step finishes
    its objective."""

    WARMUP, WINDOW, FEASIBLE = 150, 100, 1e-3
    FINAL = Settling(iterations=200, window=100, feasible=1e-4, change=1e-6)
    ROUGH = Settling(iterations=60, window=40, feasible=1e-3, change=2e-3)

    def __init__(self, rough: bool = False):
        self.settling = self.ROUGH if rough else self.FINAL
        self.history: list[float] = []
        self.objectives: list[float | None] = []
        self.before = float("inf")       # best violation before the current window
        self.fired, self.why, self.settled = False, "", False

    def stalled(self, info: dict) -> bool:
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
        if self.history[-1] <= self.FEASIBLE or n < self.WARMUP:
            return False
        recent = min(self.history[n - self.WINDOW:])
        # Feasible iterates in the window: IPOPT is at work on the objective, whatever
        # the violation does from one iteration to the next.
        if recent > max(0.5 * self.before, self.FEASIBLE):
            self.fired = True
            self.why = (f"no progress in {self.WINDOW} iterations (violation {recent:.1e}, "
                        f"best before {self.before:.1e}): {info.get('worst', '')}")
            return True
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


__all__ = ["Budget", "Settling", "StallWatch", "iteration_cost_s", "wall_net"]
