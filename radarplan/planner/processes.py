"""Planner work in worker processes (IPOPT with MUMPS is not thread-safe), handed back in
the order it was asked for, within the parent's planning budget."""

from __future__ import annotations

import multiprocessing
import os
import time
from collections.abc import Callable, Iterator

from radarplan.interrupt import Interrupted
from radarplan.planner.session import PlannerSession
from radarplan.scenario import Scenario
from radarplan.world import build_world

POLL_S = 2.0   # how often the parent looks for a stop request while it waits


def workers(jobs: int) -> int:
    """A ``*_jobs`` option: 0 is one worker per core."""
    return jobs if jobs > 0 else max(1, os.cpu_count() or 1)


def in_order(session: PlannerSession, task: Callable, jobs: int, calls: list[tuple],
             what: str, shared_out: bool = False) -> Iterator:
    """``task(budget, *args)`` for each ``args`` of ``calls`` in ``jobs`` processes, the
    results yielded in order; the workers are stopped when the caller closes the
    generator.  ``budget`` is what a worker's session needs to count the parent's budget
    (``worker_session``).  With ``shared_out`` the k-th of n calls may use
    jobs / (calls not finished when it starts) of what is left then: jobs / n for the
    first ``jobs``, n - (k - jobs) unfinished for a later one, which starts when k - jobs
    are done (1 / (n - k + 1) when jobs is 1; all of it for the last)."""
    left = session.left_s()[1]
    outer = None if left == float("inf") else left
    n = len(calls)
    pool = multiprocessing.get_context("spawn").Pool(jobs)
    try:
        # The pool hands the calls out in the order they are submitted.
        pending = [pool.apply_async(task, ((
            time.perf_counter() - session.started, time.time(), session.reserved_s, outer,
            min(1.0, jobs / (n - max(k - jobs, 0))) if shared_out else 1.0), *args))
            for k, args in enumerate(calls, start=1)]
        told = set()
        for k, job in enumerate(pending, start=1):
            while not job.ready():
                job.wait(POLL_S)
                if session.reporter.stopped():
                    raise Interrupted(f"stopped while {what} {k} was solved")
                for j, other in enumerate(pending, start=1):
                    if j not in told and other.ready():
                        told.add(j)
                        session.reporter.note(f"{what} {j} of {n} finished")
            yield job.get()
    finally:
        pool.terminate()
        pool.join()


def worker_session(scenario: Scenario, weights: dict[str, float], budget: tuple,
                   lead_in_s: float = 0.0) -> PlannerSession:
    """A session in a worker that spends the parent's budget (and share of it): what was
    spent when the work was handed out, and the time it then waited for a free worker (on
    the wall clock, which processes share); then ``fraction`` of what is left."""
    spent_s, handed_out, reserved_s, share_s, fraction = budget
    session = PlannerSession(scenario, build_world(scenario), weights, lead_in_s=lead_in_s)
    waited = max(time.time() - handed_out, 0.0)
    session.started -= spent_s + waited
    session.reserved_s = reserved_s
    if share_s is not None:
        session.share_ends = time.perf_counter() + share_s - waited
    if fraction < 1.0:
        session.share_ends = time.perf_counter() + fraction * max(session.remaining_s(), 0.0)
    return session
