"""Many scenarios at once: each one a `radarplan solve` in its own worker process.

A scenario that fails, crashes or runs past its time limit is recorded and never stops
the others; the tables say what happened to each.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path

from radarplan.common.cores import environment_for
from radarplan.common.exit_codes import ExitCode
from radarplan.common.interrupt import STOP

STATUS_BY_CODE = {ExitCode.WON: "won", ExitCode.BAD_INPUT: "bad input", ExitCode.LOST: "lost",
                  ExitCode.NO_PLAN: "no plan"}
COLUMNS = ("scenario", "verdict", "time_s", "distance_km", "fuel_kg", "max_exposure_s",
           "solve_wall_s", "exit_status", "message")


@dataclass
class JobResult:
    scenario: str
    verdict: str
    time_s: float | None
    distance_km: float | None
    fuel_kg: float | None
    max_exposure_s: float | None
    solve_wall_s: float
    exit_status: str
    message: str = ""


def collect(paths: list[Path]) -> list[Path]:
    """Scenario files named directly, or every *.yaml / *.yml in a named directory."""
    found: list[Path] = []
    for p in paths:
        if p.is_dir():
            found += sorted(q for q in p.iterdir() if q.suffix in (".yaml", ".yml"))
        else:
            found.append(p)
    return found


def _out_dirs(files: list[Path], root: Path) -> list[Path]:
    seen: dict[str, int] = {}
    out = []
    for f in files:
        n = seen.get(f.stem, 0)
        seen[f.stem] = n + 1
        out.append(root / (f.stem if n == 0 else f"{f.stem}-{n + 1}"))
    return out


_children: set[subprocess.Popen] = set()
_children_lock = threading.Lock()


def end_children(*_signal) -> None:
    """End every solve still running, with its own children (each has its own group)."""
    with _children_lock:
        running = list(_children)
    for proc in running:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass


def run_one(scenario: Path, out_dir: Path, timeout_s: float | None,
            overrides: list[str], side_by_side: int | None = None) -> JobResult:
    """One scenario solved in a process of its own; ``side_by_side``: how many such solves
    share this machine's cores with it (None: run elsewhere, on the machine's own)."""
    cmd = [sys.executable, "-m", "radarplan", "solve", str(scenario), "-o", str(out_dir),
           "--quiet", "--no-plots", *[a for o in overrides for a in ("--set", o)]]
    start = time.perf_counter()
    if STOP.is_set():
        return JobResult(str(scenario), "none", None, None, None, None, 0.0, "not run",
                         "interrupted before it started")
    # A session of its own: ending the batch ends the solve and anything it started.
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=None if side_by_side is None
                            else environment_for(side_by_side))
    with _children_lock:
        _children.add(proc)
    try:
        stdout, stderr = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return JobResult(str(scenario), "none", None, None, None, None,
                         time.perf_counter() - start, "timeout",
                         f"stopped after {timeout_s:g} s")
    finally:
        with _children_lock:
            _children.discard(proc)
    wall = time.perf_counter() - start
    status = STATUS_BY_CODE.get(proc.returncode, f"crashed (exit {proc.returncode})")
    planned = proc.returncode in (ExitCode.WON, ExitCode.LOST)
    # A failure keeps all it said (the first line is often the useful one), on one line.
    message = stdout.strip() if planned else " | ".join(
        line.strip() for line in stderr.strip().splitlines() if line.strip())
    summary_path = out_dir / "summary.json"
    if planned and summary_path.exists():
        s = json.loads(summary_path.read_text())
        return JobResult(str(scenario), s["verdict"]["verdict"], s["flight"]["time_s"],
                         s["flight"]["distance_km"], s["flight"]["fuel_kg"],
                         s["verdict"]["max_exposure_s"], wall, status, message)
    return JobResult(str(scenario), "none", None, None, None, None, wall, status, message)


def run_batch(files: list[Path], root: Path, jobs: int, timeout_s: float | None,
              overrides: list[str], submit=None, on_done=None, on_wait=None,
              every_s: float = 10.0) -> list[JobResult]:
    """Run every scenario; ``on_done(result)`` hears of each as it finishes, and in the
    local pool ``on_wait([(file, seconds running), ...])`` of those still at work after
    each ``every_s`` with none finished; ``submit(fn, *args)`` (a Dask client's, say)
    replaces the local pool of worker processes when given.  Results come back in the
    order of ``files``."""
    root.mkdir(parents=True, exist_ok=True)
    dirs = _out_dirs(files, root)
    pairs = list(zip(files, dirs, strict=True))
    if submit is not None:
        futures = [submit(run_one, f, d, timeout_s, overrides) for f, d in pairs]
        results = [f.result() for f in futures]
        for r in results:
            if on_done:
                on_done(r)
        return results
    started: dict[int, float] = {}

    def job(i: int) -> JobResult:
        started[i] = time.perf_counter()
        return run_one(*pairs[i], timeout_s, overrides, jobs)

    # Threads only wait on the solver subprocesses: IPOPT needs a process of its own.
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        futures = {pool.submit(job, i): i for i in range(len(pairs))}
        results: list[JobResult | None] = [None] * len(pairs)
        pending = set(futures)
        while pending:
            done, pending = wait(pending, timeout=every_s, return_when=FIRST_COMPLETED)
            for future in done:
                results[futures[future]] = future.result()
                if on_done:
                    on_done(future.result())
            if not done and on_wait:
                now = time.perf_counter()
                on_wait([(files[futures[f]], now - started[futures[f]])
                         for f in pending if futures[f] in started])
    return results


def _fmt(value) -> str:
    return "" if value is None else (f"{value:.2f}" if isinstance(value, float) else str(value))


def write_tables(results: list[JobResult], root: Path) -> tuple[Path, Path]:
    csv_path, md_path = root / "summary.csv", root / "summary.md"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        for r in results:
            writer.writerow({k: _fmt(v) for k, v in asdict(r).items()})
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in results:
        cells = [_fmt(v).replace("|", "/") for v in asdict(r).values()]
        lines.append("| " + " | ".join(cells) + " |")
    won = sum(r.verdict == "won" for r in results)
    lines += ["", f"{won} of {len(results)} scenarios won."]
    md_path.write_text("\n".join(lines) + "\n")
    return csv_path, md_path
