"""Fuel-flow model, Eqs. (5)-(6) of the paper (Bell 407 flight-manual fit).

``FF(v, h) = k1(h) v^2 + k2(h) v + k3(h)`` with cubic ``k_i(h)`` (v in m/s, h in m),
in a documented flow unit, scaled by ``1 + f1 * dv/dt + f2 * |dheading/dt|``.

``|dheading/dt|`` is replaced by ``sqrt(r^2 + eps^2) - eps``, which is smooth, exact at
straight flight and never more than ``eps`` below ``|r|``: so the fuel flow is
underestimated by at most ``f2 * eps * FF`` (with the default eps = 1e-4 rad/s and
f2 = 3.18, 0.032 % of FF).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from radarplan.inputs.paper import PAPER_K1, PAPER_K2, PAPER_K3
from radarplan.physics.models.aircraft import G0, dynamics, heading_rate

FLOW_UNITS_TO_KG_PER_S = {
    "lb_per_h": 0.45359237 / 3600.0,
    "kg_per_h": 1.0 / 3600.0,
    "kg_per_s": 1.0,
}


def smooth_abs(r, eps: float):
    """Smooth |r|: exact at 0, within ``eps`` below |r| everywhere."""
    return ca.sqrt(r * r + eps * eps) - eps


def _cubic(coeffs, h):
    a3, a2, a1, a0 = coeffs
    return ((a3 * h + a2) * h + a1) * h + a0


@dataclass(frozen=True)
class FuelModel:
    f1_per_mps2: float = 0.05
    f2_per_radps: float = 3.18
    k1: tuple[float, float, float, float] = PAPER_K1
    k2: tuple[float, float, float, float] = PAPER_K2
    k3: tuple[float, float, float, float] = PAPER_K3
    flow_unit: str = "lb_per_h"
    abs_smoothing_radps: float = 1e-4

    def __post_init__(self):
        if self.flow_unit not in FLOW_UNITS_TO_KG_PER_S:
            raise ValueError(f"unknown flow unit {self.flow_unit!r}")

    def base_flow(self, v, h):
        """Eq. (6) in the model's own flow unit."""
        return _cubic(self.k1, h) * v * v + _cubic(self.k2, h) * v + _cubic(self.k3, h)

    def rate_kg_per_s(self, state, control, g: float = G0, abs_turn_rate=None):
        """Eq. (5) integrand in kg/s.

        ``abs_turn_rate`` replaces the smoothed |dheading/dt| when the caller has it
        exactly (the planner splits n_y into its positive and negative parts).
        """
        h, v, gamma = state[2], state[3], state[5]
        v_dot = dynamics(state, control, g)[3]
        turn = abs_turn_rate if abs_turn_rate is not None else smooth_abs(
            heading_rate(v, gamma, control[1], g), self.abs_smoothing_radps)
        factor = 1.0 + self.f1_per_mps2 * v_dot + self.f2_per_radps * turn
        return self.base_flow(v, h) * FLOW_UNITS_TO_KG_PER_S[self.flow_unit] * factor

    def function(self, g: float = G0) -> ca.Function:
        s, u = ca.SX.sym("state", 6), ca.SX.sym("control", 3)
        return ca.Function("fuel_rate", [s, u], [self.rate_kg_per_s(s, u, g)],
                           ["state", "control"], ["kg_per_s"])
