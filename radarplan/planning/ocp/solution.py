"""Solution of one phase on its mesh, with polynomial interpolation and costates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from radarplan.planning.ocp.nodes import interpolation_matrix
from radarplan.planning.ocp.transcription import PhaseLayout


@dataclass
class PhaseSolution:
    """States at the state points, controls and costates at the collocation nodes."""

    name: str
    states: tuple[str, ...]
    controls: tuple[str, ...]
    t0: float
    tf: float
    t: np.ndarray          # (M,) state-point times
    x: np.ndarray          # (n_x, M)
    t_col: np.ndarray      # (C,) collocation times
    u: np.ndarray          # (n_u, C)
    costate: np.ndarray    # (n_x, C)
    layout: PhaseLayout

    def _locate(self, t: np.ndarray):
        t = np.atleast_1d(np.asarray(t, dtype=float))
        span = self.tf - self.t0
        tau = 2.0 * (t - self.t0) / span - 1.0 if span > 0 else np.zeros_like(t)
        starts = np.array([iv.tau0 for iv in self.layout.intervals])
        k = np.clip(np.searchsorted(starts, tau, side="right") - 1, 0, len(starts) - 1)
        return tau, k

    def _interp(self, t, values_of_interval):
        tau, k = self._locate(t)
        rows = values_of_interval(0)[1].shape[0]
        out = np.empty((rows, tau.size))
        for i in np.unique(k):
            iv = self.layout.intervals[i]
            nodes, vals = values_of_interval(i)
            mask = k == i
            out[:, mask] = vals @ interpolation_matrix(nodes, iv.to_local(tau[mask])).T
        return out

    def _state_nodes(self, i):
        iv = self.layout.intervals[i]
        return iv.state_local, self.x[:, iv.state_points]

    def _control_nodes(self, i):
        iv = self.layout.intervals[i]
        return iv.control_local, self.u[:, iv.col]

    @property
    def mesh(self):
        return self.layout.phase.mesh

    @property
    def break_times(self) -> tuple[float, ...]:
        """Times of the mesh breaks inside the phase (where the controls may jump)."""
        return tuple(float(self.t0 + (self.tf - self.t0) * b) for b in self.mesh.breaks[1:-1])

    def state(self, t) -> np.ndarray:
        """States at times ``t`` from the collocation polynomials, (n_x, len(t))."""
        return self._interp(t, self._state_nodes)

    def control(self, t) -> np.ndarray:
        """Controls at times ``t`` from the polynomial through each interval's nodes."""
        if not self.controls:
            return np.zeros((0, np.size(t)))
        return self._interp(t, self._control_nodes)

    def sample(self, phase, t_query):
        return self.state(t_query), self.control(t_query)

    def times(self, phase=None) -> tuple[float, float]:
        return self.t0, self.tf

    def value(self, name: str, t=None) -> np.ndarray:
        """One state or control by name, at the nodes or at times ``t``."""
        if name in self.states:
            i = self.states.index(name)
            return self.x[i] if t is None else self.state(t)[i]
        i = self.controls.index(name)
        return self.u[i] if t is None else self.control(t)[i]
