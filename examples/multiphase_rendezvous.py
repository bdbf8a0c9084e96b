"""Multi-phase example: a double integrator that must pass a waypoint, then park.

From x = 0 at rest, pass the waypoint x = 1 (any speed), park at x = 3; |a| <= 1,
minimum total time.  The answer is bang-bang: accelerate to x = 1.5, brake to x = 3,
t_f = 2 sqrt(3), passing the waypoint at t = sqrt(2).  Three linked phases (time and
state continuous by default): to the waypoint, on to a free switch point, and the
braking; with a phase boundary free to sit on the switch, each phase's control is
smooth and the optimum is found exactly.

Run: python examples/multiphase_rendezvous.py
"""

import math

import casadi as ca

from radarplan.planning import ocp


def dynamics(x, u, t, p):
    return ca.vertcat(x[1], u[0])


def problem(nodes: int = 6) -> ocp.Problem:
    common = dict(states=["x", "v"], controls=["a"], dynamics=dynamics,
                  control_bounds={"a": (-1, 1)}, mesh=ocp.Mesh.uniform(1, nodes))
    return ocp.Problem([
        ocp.Phase("to_waypoint", initial={"x": 0, "v": 0}, final={"x": 1}, t0=0.0,
                  tf=(0.1, 10), **common),
        ocp.Phase("onwards", t0=(0.1, 10), tf=(0.1, 20), duration=(1e-3, 20), **common),
        ocp.Phase("braking", final={"x": 3, "v": 0}, t0=(0.1, 20), tf=(0.1, 30),
                  duration=(1e-3, 20), mayer=lambda e, p: e.tf, **common),
    ])


def main() -> float:
    result = ocp.solve(problem(), "lg")
    waypoint, braking = result.phase("to_waypoint"), result.phase("braking")
    print(f"{result.status.value}: t_f = {result.objective:.7f} s (analytic "
          f"{2 * math.sqrt(3):.7f}); waypoint at t = {waypoint.tf:.5f} s (analytic "
          f"{math.sqrt(2):.5f}); braking from x = {braking.x[0, 0]:.5f} (analytic 1.5)")
    return result.objective


if __name__ == "__main__":
    main()
