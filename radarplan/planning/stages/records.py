"""What a planning run reports and returns: progress, stage, candidate and corridor
records, the Plan, and its errors."""

from __future__ import annotations

from dataclasses import dataclass, field

from radarplan.inputs.scenario import Scenario
from radarplan.physics.world import World
from radarplan.planning import ocp
from radarplan.planning.stages.types import Schedule
from radarplan.planning.verify import FlightPhase, Track, Verdict


class PlanningError(Exception):
    """No plan could be produced (the solver failed or the scenario is infeasible)."""

    work_s = 0.0      # the counted work spent before it was given up
    stopped_by = ""   # "wall_clock" when the wall-clock net ended it


class BudgetSpent(PlanningError):
    """The planning budget ran out before a stage could start."""


class Reporter:
    """Receives progress; the CLI shows it live, tests ignore it.  ``stopped()`` is how a
    caller asks the planning to stop: IPOPT stops at its next iteration and the session
    raises ``Interrupted`` after the solve."""

    def stage(self, name: str) -> None: ...

    def iteration(self, info: dict) -> None: ...

    def note(self, text: str) -> None: ...

    def finished(self, record: StageRecord) -> None: ...

    def stopped(self) -> bool:
        return False


@dataclass
class StageRecord:
    name: str
    wall_s: float
    ipopt_s: float = 0.0
    build_s: float = 0.0
    iterations: int = 0
    status: str = ""
    detail: str = ""
    reused: bool = False     # its NLP came built (a solver of the same structure)
    work_s: float = 0.0      # of the counted budget (budget.iteration_cost_s)
    variables: int = 0       # its (last round's) NLP: decision variables
    kkt_nonzeros: int = 0    # and the non-zeros of its KKT matrix


@dataclass
class CandidateRecord:
    label: str
    schedule: str
    status: str
    objective: float | None
    verdict: str
    wall_s: float
    reasons: list[str] = field(default_factory=list)


@dataclass
class CorridorRecord:
    label: str
    length_km: float | None      # of the corridor as searched (None: the first plan's)
    tracks: int | None
    search_cost: float | None    # the objective as the search estimated it at cruise speed
    objective: float | None
    verdict: str
    note: str = ""
    flown_km: float | None = None    # the distance its plan flies


@dataclass
class Plan:
    scenario: Scenario
    world: World
    schedule: Schedule
    result: ocp.Result
    verdict: Verdict
    track: Track
    phases: list[FlightPhase]
    weights: dict[str, float]
    stages: list[StageRecord] = field(default_factory=list)
    candidates: list[CandidateRecord] = field(default_factory=list)
    continuation: list[str] = field(default_factory=list)
    rules: bool = True
    no_rules: ocp.Result | None = None   # the no-rules solve this plan started from
    corridors: list[CorridorRecord] = field(default_factory=list)
    work_s: float = 0.0   # the counted budget the run spent (budget.iteration_cost_s)
    # "wall_clock" when the wall-clock net stopped a stage: such a plan may differ on
    # another machine; "" when only counted work decided it.
    stopped_by: str = ""

    @property
    def won(self) -> bool:
        return self.verdict.won


__all__ = ["BudgetSpent", "CandidateRecord", "CorridorRecord", "Plan", "PlanningError",
           "Reporter", "StageRecord"]
