"""The cores a solve may use for its worker processes: the machine's, or the share a batch
of solves running side by side hands each of them (through the environment, since each
solve is a process of its own)."""

from __future__ import annotations

import os

CORES_VAR = "RADARPLAN_CORES"


def cores() -> int:
    """This process's cores: ``RADARPLAN_CORES`` when a batch set it, else the machine's."""
    given = os.environ.get(CORES_VAR, "")
    return int(given) if given.isdigit() and int(given) > 0 else max(1, os.cpu_count() or 1)


def environment_for(jobs: int) -> dict[str, str]:
    """The environment of one of ``jobs`` solves run at once on this machine."""
    return {**os.environ, CORES_VAR: str(max(1, cores() // max(1, jobs)))}
