"""Initial guesses: from sampled trajectories, from a previous solution, or from the bounds."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from radarplan.planning.ocp.problem import Phase, ProblemDefinitionError, as_interval


@dataclass
class Guess:
    """A sampled trajectory of one phase: times, states and controls (arrays or by name)."""

    t: np.ndarray
    x: np.ndarray | Mapping[str, np.ndarray]
    u: np.ndarray | Mapping[str, np.ndarray] | None = None

    def arrays(self, phase: Phase) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(self.t, dtype=float).ravel()
        if t.size < 2 or np.any(np.diff(t) < 0) or t[-1] <= t[0]:
            raise ProblemDefinitionError(f"guess for phase {phase.name!r}: times must be "
                                         "non-decreasing with at least two distinct values")
        x = _rows(self.x, phase.states, t.size, phase.name, "x")
        u = _rows(self.u if self.u is not None else {}, phase.controls, t.size, phase.name, "u",
                  default=_control_defaults(phase))
        return t, x, u

    def sample(self, phase: Phase, t_query: np.ndarray):
        t, x, u = self.arrays(phase)
        xs = np.vstack([np.interp(t_query, t, row) for row in x]) if x.size else x
        us = np.vstack([np.interp(t_query, t, row) for row in u]) if u.size else \
            np.zeros((0, np.size(t_query)))
        return xs, us

    def times(self, phase: Phase) -> tuple[float, float]:
        t = np.asarray(self.t, dtype=float).ravel()
        return float(t[0]), float(t[-1])


def _rows(value, names, n, phase_name, label, default=None):
    if isinstance(value, Mapping):
        unknown = set(value) - set(names)
        if unknown:
            raise ProblemDefinitionError(f"guess for phase {phase_name!r}: unknown {label} "
                                         f"names {sorted(unknown)}")
        rows = []
        for i, name in enumerate(names):
            if name in value:
                rows.append(np.broadcast_to(np.asarray(value[name], dtype=float), (n,)))
            elif default is not None:
                rows.append(np.full(n, default[i]))
            else:
                raise ProblemDefinitionError(f"guess for phase {phase_name!r}: {label} "
                                             f"{name!r} missing")
        return np.vstack(rows) if rows else np.zeros((0, n))
    arr = np.atleast_2d(np.asarray(value, dtype=float))
    if arr.shape != (len(names), n):
        raise ProblemDefinitionError(f"guess for phase {phase_name!r}: {label} has shape "
                                     f"{arr.shape}, expected {(len(names), n)}")
    return arr


def pick(lo: float, hi: float, default: float) -> float:
    """A representative value of [lo, hi]: the value if fixed, the middle if finite."""
    if lo == hi or (np.isfinite(lo) and np.isfinite(hi)):
        return 0.5 * (lo + hi)
    if np.isfinite(lo):
        return max(lo, default)
    if np.isfinite(hi):
        return min(hi, default)
    return default


def _control_defaults(phase: Phase) -> np.ndarray:
    lo, hi = phase.bounds_vector(phase.control_bounds, phase.controls)
    return np.array([pick(a, b, 0.0) for a, b in zip(lo, hi, strict=True)])


class DefaultGuess:
    """Straight lines between the boundary values the bounds suggest.

    A free initial time or state is taken from where the previous phase's guess ended.
    """

    def __init__(self, phase: Phase, previous_end: tuple[float, dict[str, float]] | None):
        self.phase = phase
        t0lo, t0hi = as_interval(phase.t0, "t0")
        prev_t, prev_x = previous_end if previous_end else (0.0, {})
        # A free start time continues from the previous phase's end, inside the bounds.
        self.t0 = float(np.clip(prev_t, t0lo, t0hi)) if previous_end and t0lo < t0hi else \
            pick(t0lo, t0hi, prev_t)
        tflo, tfhi = as_interval(phase.tf, "tf")
        dlo, dhi = as_interval(phase.duration, "duration")
        if tflo == tfhi:
            self.tf = tflo
        else:
            d = pick(max(dlo, tflo - self.t0), min(dhi, tfhi - self.t0), 1.0)
            self.tf = self.t0 + (d if d > 0 else 1.0)
        s_lo, s_hi = phase.bounds_vector(phase.state_bounds, phase.states)
        i_lo, i_hi = phase.bounds_vector(phase.initial, phase.states, (s_lo, s_hi))
        f_lo, f_hi = phase.bounds_vector(phase.final, phase.states, (s_lo, s_hi))
        self.x0 = np.array([
            pick(i_lo[k], i_hi[k], prev_x.get(n, 0.0)) if n in phase.initial or n not in prev_x
            else np.clip(prev_x[n], i_lo[k], i_hi[k]) for k, n in enumerate(phase.states)])
        self.xf = np.array([pick(f_lo[k], f_hi[k], self.x0[k]) if n in phase.final else
                            np.clip(self.x0[k], f_lo[k], f_hi[k])
                            for k, n in enumerate(phase.states)])
        self.u = _control_defaults(phase)

    def times(self, phase: Phase) -> tuple[float, float]:
        return self.t0, self.tf

    def sample(self, phase: Phase, t_query: np.ndarray):
        s = (np.asarray(t_query) - self.t0) / (self.tf - self.t0)
        x = self.x0[:, None] + (self.xf - self.x0)[:, None] * s[None, :]
        return x, np.repeat(self.u[:, None], np.size(t_query), axis=1)
