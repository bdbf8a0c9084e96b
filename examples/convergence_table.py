"""Spectral convergence on a problem with a known solution; prints a Markdown table.

min 1/2 int_0^1 (x^2 + u^2) dt, x' = u, x(0) = 1:
x = cosh(1 - t)/cosh(1), costate sinh(1 - t)/cosh(1), J = tanh(1)/2.

Run: python examples/convergence_table.py
"""

import math

import numpy as np

from radarplan.planning import ocp


def errors(method: str, nodes: int) -> tuple[float, float, float]:
    phase = ocp.Phase("lq", ["x"], ["u"], lambda x, u, t, p: u, initial={"x": 1.0},
                      t0=0.0, tf=1.0, lagrange=lambda x, u, t, p: 0.5 * (x[0] ** 2 + u[0] ** 2),
                      mesh=ocp.Mesh.uniform(1, nodes))
    r = ocp.solve(ocp.Problem([phase]), method, tolerance=1e-14)
    ph = r.phases[0]
    state = np.max(np.abs(ph.x[0] - np.cosh(1 - ph.t) / math.cosh(1)))
    costate = np.max(np.abs(ph.costate[0] - np.sinh(1 - ph.t_col) / math.cosh(1)))
    return state, costate, abs(r.objective - 0.5 * math.tanh(1))


def main():
    print("| nodes | LG state | LG costate | LG objective | LGR state | LGR costate | LGR objective |")
    print("|---|---|---|---|---|---|---|")
    for n in (2, 3, 4, 6, 8, 10, 12):
        cells = [f"{e:.1e}" for m in ocp.METHODS for e in errors(m, n)]
        print(f"| {n} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
