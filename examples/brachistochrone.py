"""Single-phase example: the brachistochrone (Dymos' version), by both methods.

Run: python examples/brachistochrone.py
"""

import math

import casadi as ca

from radarplan.planning import ocp

G = 9.80665


def dynamics(x, u, t, p):
    v, theta = x[2], u[0]  # theta measured from the vertical
    return ca.vertcat(v * ca.sin(theta), -v * ca.cos(theta), G * ca.cos(theta))


def problem(mesh: ocp.Mesh | None = None) -> ocp.Problem:
    phase = ocp.Phase(
        "descent", states=["x", "y", "v"], controls=["theta"], dynamics=dynamics,
        state_bounds={"x": (0, 10), "y": (0, 10), "v": (0, 100)},
        control_bounds={"theta": (0.01, math.pi - 0.01)},
        initial={"x": 0, "y": 10, "v": 0}, final={"x": 10, "y": 5},
        t0=0.0, tf=(0.5, 10), mayer=lambda e, p: e.tf,
        mesh=mesh or ocp.Mesh.uniform(intervals=4, nodes=10))
    return ocp.Problem([phase])


def main() -> dict[str, float]:
    times = {}
    for method in ocp.METHODS:
        result = ocp.solve(problem(), method)
        times[method] = result.phase("descent").tf
        print(f"{method}: {result.status.value}, t_f = {result.objective:.7f} s "
              f"(Dymos: 1.8016031), {result.stats.iterations} iterations")
    return times


if __name__ == "__main__":
    main()
