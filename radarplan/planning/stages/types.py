"""The planner's vocabulary: phase plans, schedules and quiet sectors."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from radarplan.inputs.scenario import PhaseKind


@dataclass(frozen=True)
class Crossing:
    """A radar's aspect leaving one quiet arc for another across a peak."""

    radar: int
    time_s: float
    from_arc: int
    to_arc: int
    needs_exposure: bool
    # The aspect change the crossing needs (rad, signed: from the last sample in the old
    # arc to the first in the new one, plus the sectors' margins) and, at the crossing,
    # how fast the aspect moves with the nose held (rad/s).  None: not known.
    change_rad: float | None = None
    sight_rate: float | None = None


@dataclass(frozen=True)
class Sampled:
    """A path as samples: times from its start, states (6, n), the plan's split controls
    (4, n), and each leg's end time.  What the scheduler plans along."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    leg_ends: list[float]


@dataclass(frozen=True)
class Sector:
    """Keep the aspect of one radar within ``half_rad`` of ``centre_rad`` (a quiet arc)."""

    radar: int
    centre_rad: float
    half_rad: float


@dataclass
class PhasePlan:
    kind: PhaseKind
    leg: int
    duration_guess_s: float = 60.0
    sectors: tuple[Sector, ...] = ()
    crossings: tuple[int, ...] = ()

    @property
    def name(self) -> str:
        return f"leg{self.leg + 1}_{self.kind}"


@dataclass
class Schedule:
    """Phases of the whole route in order (each knows its leg)."""

    phases: list[PhasePlan] = field(default_factory=list)

    @staticmethod
    def free(legs: int) -> Schedule:
        """One phase per leg with no radar rule."""
        return Schedule([PhasePlan(PhaseKind.FREE, leg, 600.0) for leg in range(legs)])

    def names(self) -> list[str]:
        counts: dict[str, int] = {}
        out = []
        for ph in self.phases:
            counts[ph.name] = counts.get(ph.name, 0) + 1
            out.append(f"{ph.name}{counts[ph.name]}")
        return out

    def describe(self) -> str:
        legs: dict[int, list[str]] = {}
        for ph in self.phases:
            legs.setdefault(ph.leg, []).append(ph.kind[0].upper())
        return " | ".join(f"leg {k + 1}: {' '.join(v)}" for k, v in sorted(legs.items()))

    def exposures(self) -> int:
        return sum(ph.kind == PhaseKind.EXPOSURE for ph in self.phases)

    def stealth_runs(self) -> list[tuple[int, int, bool]]:
        """(first, last, interior) index ranges of consecutive stealth phases.

        ``interior`` runs lie between two exposures: they must last at least t_loss.
        """
        runs, i, n = [], 0, len(self.phases)
        while i < n:
            if self.phases[i].kind != PhaseKind.STEALTH:
                i += 1
                continue
            j = i
            while j + 1 < n and self.phases[j + 1].kind == PhaseKind.STEALTH:
                j += 1
            interior = i > 0 and j < n - 1
            runs.append((i, j, interior))
            i = j + 1
        return runs
