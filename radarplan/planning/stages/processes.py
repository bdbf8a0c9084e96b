"""Planner work in worker processes (IPOPT with MUMPS is not thread-safe), handed back in
the order it was asked for, within the parent's planning budget: each worker spends its
share of the counted budget as it stood at hand-out, and the parent is charged what the
work it takes back counted."""

from __future__ import annotations

import dataclasses
import multiprocessing
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass

from radarplan.common.cores import cores
from radarplan.common.interrupt import Interrupted
from radarplan.inputs.scenario import Scenario
from radarplan.physics.world import build_world
from radarplan.planning.stages.records import Reporter
from radarplan.planning.stages.session import PlannerSession

POLL_S = 2.0   # how often the parent looks for a stop request while it waits
RELAY_S = 0.5  # how often it shows what the workers of ``in_order`` said meanwhile
_progress = None   # in such a worker: where its reporter sends what it does


def workers(jobs: int, busy: int = 0) -> int:
    """A ``*_jobs`` option: 0 is one worker per core not ``busy`` with other work."""
    return jobs if jobs > 0 else max(1, cores() - busy)


@dataclass(frozen=True)
class Handout:
    """What a worker's session needs to spend the parent's budget."""
    spent_s: float            # of the counted budget, when the work was handed out
    wall_left_s: float        # of the parent's wall-clock net then
    reserved_s: float = 0.0   # kept back for a stage still to come
    share_s: float | None = None   # left of the parent's share then (None: no share)
    fraction: float = 1.0     # of what is left when the work starts
    tag: str = ""             # the work's name in the parent's progress ("candidate 2")


def in_order(session: PlannerSession, task: Callable, jobs: int, calls: list[tuple],
             what: str, shared_out: bool = False, names: list[str] | None = None
             ) -> Iterator:
    """``task(handout, *args)`` for each ``args`` of ``calls`` in ``jobs`` processes, the
    results yielded in order; the workers are stopped when the caller closes the
    generator.  With ``shared_out`` each call gets an even part of what is left now, as
    it would one after another: the plans do not depend on ``jobs``."""
    left = session.budget.left_s()[1]
    n = len(calls)
    names = names or [f"{what} {k}" for k in range(1, n + 1)]
    context = multiprocessing.get_context("spawn")
    # Simple: a put is in the pipe when it returns, so a worker's last words come before
    # its result (a Queue's feeder thread may send them after).
    said = context.SimpleQueue()
    pool = context.Pool(jobs, initializer=_listen, initargs=(said,))
    try:
        # The pool hands the calls out in the order they are submitted.
        pending = [pool.apply_async(task, (Handout(
            session.budget.spent_s(), session.budget.wall_left_s(), session.budget.reserved_s,
            None if left == float("inf") else left,
            1.0 / n if shared_out else 1.0, names[k - 1]), *args))
            for k, args in enumerate(calls, start=1)]
        told = set()
        for k, job in enumerate(pending, start=1):
            while not job.ready():
                job.wait(RELAY_S)
                _relay(said, session.reporter)
                if session.reporter.stopped():
                    raise Interrupted(f"stopped while {names[k - 1]} was solved")
                for j, other in enumerate(pending, start=1):
                    if j not in told and other.ready():
                        told.add(j)
                        session.reporter.note(f"{names[j - 1]} finished ({len(told)} of {n})")
            _relay(said, session.reporter)
            yield job.get()
    finally:
        pool.terminate()
        pool.join()


def _listen(said) -> None:
    global _progress
    _progress = said


class Forwarder(Reporter):
    """A worker's reporter: what it does, sent to the parent's (``_relay``) tagged with
    the work's name; iterations at most every EVERY_S, as a log shows them."""

    EVERY_S = 1.0

    def __init__(self, said, tag: str):
        self.said, self.tag, self.last = said, tag, 0.0

    def stage(self, name: str) -> None:
        self.said.put(("note", self.tag, name))

    def iteration(self, info: dict) -> None:
        now = time.perf_counter()
        if now - self.last >= self.EVERY_S:
            self.last = now
            self.said.put(("iteration", self.tag, {k: info[k] for k in (
                "iteration", "objective", "infeasibility", "stage") if k in info}))

    def note(self, text: str) -> None:
        self.said.put(("note", self.tag, text))

    def finished(self, record) -> None:
        self.said.put(("finished", self.tag, record))


def _relay(said, reporter: Reporter) -> None:
    """What the workers said since the last look, shown by the parent's reporter."""
    while not said.empty():
        kind, tag, what = said.get()
        if kind == "note":
            reporter.note(f"{tag}: {what}")
        elif kind == "iteration":
            reporter.iteration({**what, "where": f"{tag}: {what.get('stage', '')}"})
        else:
            reporter.finished(dataclasses.replace(what, name=f"{tag}: {what.name}"))


def worker_session(scenario: Scenario, weights: dict[str, float], handout: Handout,
                   lead_in_s: float = 0.0) -> PlannerSession:
    """A session in a worker that spends the parent's budget (and share of it) as it
    stood at hand-out, then its fraction of what is left."""
    # Only the workers of ``in_order`` speak: a Background's work runs beside the
    # parent's own, whose progress it would muddle.
    reporter = None if _progress is None else Forwarder(_progress, handout.tag)
    session = PlannerSession(scenario, build_world(scenario), weights, reporter,
                             lead_in_s=lead_in_s)
    session.budget.resume(handout.spent_s, handout.reserved_s, handout.share_s,
                          handout.fraction, handout.wall_left_s)
    return session


class Background:
    """One task in a worker process, started now and collected later (while the parent
    plans something else), within the parent's planning budget (``fraction`` of what is
    left of it now)."""

    def __init__(self, session: PlannerSession, task: Callable, args: tuple,
                 fraction: float = 1.0):
        self.session = session
        session.side_workers += 1
        self.pool = multiprocessing.get_context("spawn").Pool(1)
        self.started_at_s = session.budget.spent_s()
        self.job = self.pool.apply_async(task, (Handout(
            self.started_at_s, session.budget.wall_left_s(), session.budget.reserved_s,
            fraction=fraction), *args))

    def result(self, session: PlannerSession, what: str):
        """The task's return value, once it is done; the worker is then stopped."""
        try:
            while not self.job.ready():
                self.job.wait(POLL_S)
                if session.reporter.stopped():
                    raise Interrupted(f"stopped while {what} was planned")
            return self.job.get()
        finally:
            self.close()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
            self.pool = None
            self.session.side_workers -= 1
