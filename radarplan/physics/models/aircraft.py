"""3-DOF point-mass dynamics driven by load factors, Eq. (4) of the paper.

State ``[x, y, h, v, heading, gamma]`` (m, m, m, m/s, rad, rad), control
``[n_x, n_y, n_h]`` (load factors in g).  Heading is the ground-track angle
counter-clockwise from the x (east) axis; gamma is the flight-path angle.
"""

from __future__ import annotations

import casadi as ca

G0 = 9.80665
STATE_NAMES = ("x", "y", "h", "v", "heading", "gamma")
CONTROL_NAMES = ("n_x", "n_y", "n_h")
N_STATE, N_CONTROL = len(STATE_NAMES), len(CONTROL_NAMES)


def heading_rate(v, gamma, n_y, g: float = G0):
    return g * n_y / (v * ca.cos(gamma))


def dynamics(state, control, g: float = G0):
    """Time derivative of the state (CasADi expression, one column)."""
    _, _, _, v, heading, gamma = (state[i] for i in range(N_STATE))
    n_x, n_y, n_h = (control[i] for i in range(N_CONTROL))
    return ca.vertcat(
        v * ca.cos(gamma) * ca.cos(heading),
        v * ca.cos(gamma) * ca.sin(heading),
        v * ca.sin(gamma),
        g * (n_x - ca.sin(gamma)),
        heading_rate(v, gamma, n_y, g),
        g * (n_h - ca.cos(gamma)) / v,
    )


def dynamics_function(g: float = G0) -> ca.Function:
    s, u = ca.SX.sym("state", N_STATE), ca.SX.sym("control", N_CONTROL)
    return ca.Function("dynamics", [s, u], [dynamics(s, u, g)], ["state", "control"], ["rate"])
