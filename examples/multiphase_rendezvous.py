"""Multi-phase example: a double integrator that must pass a waypoint, then park.

Phase 1 flies from x = 0 to the waypoint x = 1 (any speed), phase 2 from there to
x = 3 at rest; |a| <= 1 in both, minimum total time.  The phases are linked by time
and state continuity (the default).  Analytic answer: accelerate all the way to
x = 1.5 (the waypoint is passed at full acceleration), then brake: t_f = 2 sqrt(3).

Run: python examples/multiphase_rendezvous.py
"""

import math

import casadi as ca

from radarplan import ocp


def dynamics(x, u, t, p):
    return ca.vertcat(x[1], u[0])


def problem(nodes: int = 8) -> ocp.Problem:
    common = dict(states=["x", "v"], controls=["a"], dynamics=dynamics,
                  control_bounds={"a": (-1, 1)}, mesh=ocp.Mesh.uniform(2, nodes))
    to_waypoint = ocp.Phase("to_waypoint", initial={"x": 0, "v": 0}, final={"x": 1},
                            t0=0.0, tf=(0.1, 10), **common)
    to_park = ocp.Phase("to_park", final={"x": 3, "v": 0}, t0=(0.1, 10), tf=(0.1, 20),
                        mayer=lambda e, p: e.tf, **common)
    return ocp.Problem([to_waypoint, to_park])


def main() -> float:
    result = ocp.solve(problem(), "lg", refine=ocp.Refinement(tolerance=1e-6, max_rounds=4))
    waypoint = result.phase("to_waypoint")
    print(f"{result.status.value}: t_f = {result.objective:.6f} s "
          f"(analytic {2 * math.sqrt(3):.6f}), waypoint reached at t = {waypoint.tf:.4f} s "
          f"(analytic {math.sqrt(2):.4f}), mesh rounds {len(result.stats.rounds)}")
    return result.objective


if __name__ == "__main__":
    main()
