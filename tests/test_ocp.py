"""The generic OCP layer against published optima and analytic solutions."""

import dataclasses
import math
import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

from radarplan.planning import ocp

G = 9.80665


def brachistochrone(mesh=None):
    # Dymos' brachistochrone: theta from the vertical, start (0, 10) at rest, end x=10, y=5.
    def dynamics(x, u, t, p):
        v, theta = x[2], u[0]
        return ca.vertcat(v * ca.sin(theta), -v * ca.cos(theta), G * ca.cos(theta))

    return ocp.Problem([ocp.Phase(
        "descent", ["x", "y", "v"], ["theta"], dynamics,
        state_bounds={"x": (0, 10), "y": (0, 10), "v": (0, 100)},
        control_bounds={"theta": (0.01, math.pi - 0.01)},
        initial={"x": 0, "y": 10, "v": 0}, final={"x": 10, "y": 5},
        t0=0.0, tf=(0.5, 10), mayer=lambda e, p: e.tf,
        mesh=mesh or ocp.Mesh.uniform(4, 10))])


def lq(nodes, intervals=1):
    # min 1/2 int_0^1 (x^2 + u^2), x' = u, x(0) = 1: x = cosh(1-t)/cosh(1),
    # costate lambda = sinh(1-t)/cosh(1), J = tanh(1)/2.
    return ocp.Problem([ocp.Phase(
        "lq", ["x"], ["u"], lambda x, u, t, p: u, initial={"x": 1.0}, t0=0.0, tf=1.0,
        lagrange=lambda x, u, t, p: 0.5 * (x[0] ** 2 + u[0] ** 2),
        mesh=ocp.Mesh.uniform(intervals, nodes))])


def sliding_mass(n_phases, nodes=1, between=True):
    phases = []
    for k in range(n_phases):
        last = k == n_phases - 1
        phases.append(ocp.Phase(
            f"p{k}", ["x", "v"], ["f"], lambda x, u, t, p: ca.vertcat(x[1], u[0]),
            control_bounds={"f": (-20, 20)},
            initial={"x": 0, "v": 0} if k == 0 else {},
            final={"x": 1, "v": 0} if last else {},
            t0=0.0 if k == 0 else (0, 10), tf=(0, 10), duration=(1e-3, 10),
            mayer=(lambda e, p: e.tf) if last else None, mesh=ocp.Mesh.uniform(1, nodes),
            bound_between_nodes=between))
    return ocp.Problem(phases)


@pytest.mark.parametrize("method", ocp.METHODS)
def test_brachistochrone_matches_dymos(method):
    r = ocp.solve(brachistochrone(), method)
    assert r.status is ocp.Status.CONVERGED and r.success
    assert r.objective == pytest.approx(1.8016031, rel=1e-5)
    assert r.max_violation < 1e-6


def test_methods_agree_on_brachistochrone_path():
    a, b = (ocp.solve(brachistochrone(), m) for m in ocp.METHODS)
    t = np.linspace(0, min(a.phases[0].tf, b.phases[0].tf), 30)
    assert a.sol(t)[0] == pytest.approx(b.sol(t)[0], abs=1e-4)


@pytest.mark.parametrize("n_phases", [2, 3, 4])
@pytest.mark.parametrize("method, nodes", [("lg", 1), ("lg", 3), ("lgr", 2), ("lgr", 3)])
def test_sliding_mass_split_into_phases(n_phases, method, nodes):
    # Bang-bang: +20 then -20, t_f = 2 / sqrt(20); a phase boundary can sit on the switch.
    r = ocp.solve(sliding_mass(n_phases, nodes), method)
    assert r.success
    assert r.objective == pytest.approx(2 / math.sqrt(20), rel=1e-6)
    for a, b in zip(r.phases, r.phases[1:], strict=False):
        assert b.t0 == pytest.approx(a.tf, abs=1e-9)
        assert b.x[:, 0] == pytest.approx(a.x[:, -1], abs=1e-9)


def test_control_bounds_at_nodes_only_let_the_optimiser_cheat():
    # Bounded only at its nodes, a 2-node control polynomial exceeds |f| = 20 between
    # them and "beats" the true minimum time; bounding it between nodes prevents that.
    cheat = ocp.solve(sliding_mass(2, nodes=2, between=False), "lg")
    assert cheat.objective < 2 / math.sqrt(20) * 0.99
    honest = ocp.solve(sliding_mass(2, nodes=2, between=True), "lg")
    assert honest.objective == pytest.approx(2 / math.sqrt(20), rel=1e-6)


@pytest.mark.parametrize("method", ocp.METHODS)
def test_spectral_convergence_and_costates(method):
    errors = []
    for n in (3, 5, 7, 9):
        r = lq(n)
        res = ocp.solve(r, method)
        ph = res.phases[0]
        errors.append(np.max(np.abs(ph.x[0] - np.cosh(1 - ph.t) / np.cosh(1))))
        assert res.objective == pytest.approx(0.5 * math.tanh(1), abs=max(errors[-1], 1e-12) * 10)
    assert all(b < a / 20 for a, b in zip(errors, errors[1:], strict=False))
    assert errors[-1] < 1e-9
    res = ocp.solve(lq(12), method)
    ph = res.phases[0]
    assert ph.costate[0] == pytest.approx(np.sinh(1 - ph.t_col) / np.cosh(1), abs=1e-9)


def test_interpolant_between_nodes():
    res = ocp.solve(lq(6, intervals=3), "lg")
    t = np.random.default_rng(3).uniform(0, 1, 50)
    x, u = res.sol(t)
    assert x[0] == pytest.approx(np.cosh(1 - t) / np.cosh(1), abs=1e-6)
    assert u[0] == pytest.approx(-np.sinh(1 - t) / np.cosh(1), abs=1e-5)


def _hypersensitive(tf=50.0):
    return ocp.Problem([ocp.Phase(
        "h", ["x"], ["u"], lambda x, u, t, p: -x ** 3 + u, initial={"x": 1.0},
        final={"x": 1.5}, t0=0.0, tf=tf, lagrange=lambda x, u, t, p: 0.5 * (x[0] ** 2 + u[0] ** 2),
        mesh=ocp.Mesh.uniform(4, 6))])


def test_hypersensitive_needs_and_gets_mesh_refinement():
    rule = ocp.Refinement(tolerance=1e-6, max_rounds=10)
    r = ocp.solve(_hypersensitive(), "lg", refine=rule)
    assert r.success and r.mesh_converged
    first, last = r.stats.rounds[0], r.stats.rounds[-1]
    assert first.max_error > 1e-3 and last.max_error <= 1e-6
    assert sum(last.nodes["h"]) > sum(first.nodes["h"])
    # For a long horizon the cost is the sum of two infinite-horizon boundary layers,
    # from the HJB equation: V'(x) = -x^3 + x sqrt(x^4 + 1) leaving x = 1, and
    # x^3 + x sqrt(x^4 + 1) arriving at x = 1.5; GPOPS-II reports 3.3620563 (t_f = 10000).
    hjb = quad(lambda x: -x**3 + x * math.sqrt(x**4 + 1), 0, 1)[0] + \
        quad(lambda x: x**3 + x * math.sqrt(x**4 + 1), 0, 1.5)[0]
    assert r.objective == pytest.approx(hjb, rel=1e-6)
    assert r.objective == pytest.approx(3.3620563, rel=1e-6)


def test_refinement_on_lgr_too():
    r = ocp.solve(_hypersensitive(), "lgr", refine=ocp.Refinement(tolerance=1e-5, max_rounds=10))
    assert r.mesh_converged and r.objective == pytest.approx(3.3620563, rel=1e-5)


def test_infeasible_problem_reports_infeasible():
    ph = ocp.Phase("p", ["x"], ["u"], lambda x, u, t, p: u, control_bounds={"u": (-1, 1)},
                   initial={"x": 0.0}, final={"x": 5.0}, t0=0.0, tf=1.0,
                   lagrange=lambda x, u, t, p: u[0] ** 2)
    r = ocp.solve(ocp.Problem([ph]))
    assert r.status is ocp.Status.INFEASIBLE and not r.success
    assert r.max_violation > 1.0 and r.worst_constraint


def test_limits_and_bad_options_are_not_success():
    assert ocp.solve(brachistochrone(), max_iterations=2).status is ocp.Status.ITERATION_LIMIT
    r = ocp.solve(brachistochrone(), ipopt_options={"linear_solver": "ma27"})
    assert r.status is ocp.Status.FAILED and not r.success and r.message == "Invalid_Option"


def test_warm_start_from_a_solution_on_another_mesh():
    coarse = ocp.solve(brachistochrone(ocp.Mesh.uniform(2, 6)))
    fine_cold = ocp.solve(brachistochrone(ocp.Mesh.uniform(5, 12)))
    fine_warm = ocp.solve(brachistochrone(ocp.Mesh.uniform(5, 12)), guess=coarse)
    assert fine_warm.success
    assert fine_warm.objective == pytest.approx(fine_cold.objective, rel=1e-7)
    assert fine_warm.stats.iterations < fine_cold.stats.iterations


def test_guess_from_sampled_trajectory():
    t = np.linspace(0, 2, 5)
    g = ocp.Guess(t=t, x={"x": t * 5, "y": 10 - 2.5 * t, "v": 5 * t}, u={"theta": np.full(5, 1.5)})
    r = ocp.solve(brachistochrone(), guess={"descent": g})
    assert r.objective == pytest.approx(1.8016031, rel=1e-5)


def test_static_parameter_and_user_link():
    # Phase a: x' = k for 1 s from 0; phase b: x jumps by +1 at the link, then x' = k for
    # 1 s to reach 5: 2k + 1 = 5, so k = 2.
    dyn = lambda x, u, t, p: p[0]  # noqa: E731
    a = ocp.Phase("a", ["x"], [], dyn, initial={"x": 0.0}, t0=0.0, tf=1.0)
    b = ocp.Phase("b", ["x"], [], dyn, final={"x": 5.0}, t0=1.0, tf=2.0)
    link = ocp.Link("a", "b", lambda ea, eb, p: eb.x0[0] - ea.xf[0] - 1.0)
    prob = ocp.Problem([a, b], parameters=[ocp.Parameter("k", -10, 10)], links=[link],
                       link_phases=False)
    r = ocp.solve(prob)
    assert r.success and r.parameters["k"] == pytest.approx(2.0, abs=1e-8)


def test_path_constraint_is_held_at_the_nodes():
    # The free cycloid dips below the end point (x span 10 > 5 pi / 2); forbidding that
    # (y >= 5 m) must cost time, and no node may dip.
    prob = brachistochrone()
    ph = prob.phases[0]
    ph.path = (ocp.PathConstraint(lambda x, u, t, p: x[1], lower=5.0, upper=np.inf, name="floor"),)
    free = ocp.solve(brachistochrone())
    assert np.min(free.phases[0].x[1]) < 4.9
    r = ocp.solve(prob)
    assert r.success and r.objective > 1.8016031 * 1.0005
    assert np.min(r.phases[0].x[1]) >= 5.0 - 1e-6


def test_iteration_callback_reports_and_can_stop():
    seen = []
    r = ocp.solve(brachistochrone(), on_iteration=seen.append)
    assert r.success and len(seen) >= r.stats.iterations
    stopped = ocp.solve(brachistochrone(), on_iteration=lambda it: it["iteration"] >= 2)
    assert stopped.status is ocp.Status.STOPPED and not stopped.success


def test_an_iterate_the_callback_accepts_is_the_one_returned():
    seen = []

    def accept_fourth(info):
        seen.append(info)
        return ocp.ACCEPT if info["iteration"] == 4 else False
    r = ocp.solve(brachistochrone(), on_iteration=accept_fourth)
    assert r.status is ocp.Status.ACCEPTABLE and r.success
    assert len(seen) == 4
    # Not the optimum (1.8016 s): the point IPOPT stood at, its objective as reported then.
    assert r.objective == pytest.approx(seen[-1]["objective"], rel=1e-12)
    assert abs(r.objective - 1.8016031) > 1e-6


@pytest.mark.parametrize("make, fragment", [
    (lambda: ocp.Phase("p", ["x"], ["u"], lambda x, u, t, p: u,
                       state_bounds={"x": (1, 0)}), "exceeds upper bound"),
    (lambda: ocp.Phase("p", ["x"], ["u"], lambda x, u, t, p: u,
                       initial={"y": 0}), "unknown variable 'y'"),
    (lambda: ocp.Phase("p", ["x", "x"], [], lambda x, u, t, p: x), "unique"),
    (lambda: ocp.Mesh((3, 3), (0.0, 0.7, 0.5)), "increase strictly"),
    (lambda: ocp.Mesh((3,), (0.0, 0.5, 1.0)), "need 2 breaks"),
    (lambda: ocp.solve(ocp.Problem([ocp.Phase("p", ["x", "y"], ["u"], lambda x, u, t, p: u,
                                              tf=1.0)])),
     "returned 1 values for 2 states"),
    # A free end time left out would be (0, inf): IPOPT shrinks it below zero.
    (lambda: ocp.Phase("p", ["x"], ["u"], lambda x, u, t, p: u), "give tf"),
    (lambda: ocp.solve(brachistochrone(), "chebyshev"), "unknown method"),
    (lambda: ocp.solve(brachistochrone(), guess={"descent": ocp.Guess(
        t=[0, 1], x=np.zeros((2, 2)))}), "shape"),
    (lambda: ocp.Problem([]), "at least one phase"),
    (lambda: ocp.Phase("p", ["x"], ["u"], lambda x, u, t, p: u, state_bounds={"x": (0, 1)},
                       initial={"x": 2.0}, tf=1.0).bounds_vector({"x": 2.0}, ["x"],
                                                         (np.array([0.0]), np.array([1.0]))),
     "no feasible value"),
])
def test_bad_definitions_raise_clear_errors(make, fragment):
    with pytest.raises(ocp.ProblemDefinitionError, match=fragment):
        make()


def test_phase_integrals_reach_the_endpoint_functions():
    # x' = 1 from 0 over a free duration T: int x dt = T^2 / 2; asking for it to equal 2
    # gives T = 2.
    ph = ocp.Phase("p", ["x"], [], lambda x, u, t, p: 1.0, initial={"x": 0.0}, t0=0.0,
                   tf=(0.1, 10), integrals=lambda x, u, t, p: x[0],
                   boundary=[ocp.BoundaryConstraint(lambda e, p: e.q[0], 2.0, 2.0)],
                   mayer=lambda e, p: 0.0)
    r = ocp.solve(ocp.Problem([ph]))
    assert r.success and r.phases[0].tf == pytest.approx(2.0, rel=1e-8)


@pytest.mark.parametrize("build", [ocp.Build(expand=True), ocp.Build("casadi", expand=True),
                                   ocp.Build("casadi", expand=False)])
def test_build_variants_give_the_same_answer(build):
    r = ocp.solve(brachistochrone(), build=build)
    assert r.objective == pytest.approx(1.8016031, rel=1e-5)


def test_round_stats_carry_ipopt_infeasibilities():
    r = ocp.solve(brachistochrone())
    last = r.stats.rounds[-1]
    assert last.inf_pr is not None and last.inf_pr < 1e-6 and last.inf_du < 1e-6
    assert last.n_variables > 0 and last.iterations == r.stats.iterations


def test_reused_nlp_with_other_bounds_matches_fresh_builds():
    # One NLP with the y >= 5 floor, built once: with the floor lifted it is the free
    # brachistochrone (Dymos' 1.8016 s, dipping below y = 5); with the end time held in
    # 3-4 s the minimum is tf = 3 s on the floor; with its own bounds it must match a
    # fresh build of the floored problem.  The re-solves build nothing.
    def floored():
        prob = brachistochrone()
        prob.phases[0].path = (ocp.PathConstraint(lambda x, u, t, p: x[1], lower=5.0,
                                                  upper=np.inf, name="floor"),)
        return prob

    prob = floored()
    first = ocp.solve(prob, bounds=ocp.Bounds(path={"floor": (-np.inf, np.inf)}))
    assert first.success and first.objective == pytest.approx(1.8016031, rel=1e-5)
    assert np.min(first.phases[0].x[1]) < 4.9
    held = ocp.solve(prob, guess=first, reuse=first, bounds=ocp.Bounds(tf={"descent": (3.0, 4.0)}))
    assert held.success and held.objective == pytest.approx(3.0, abs=1e-6)
    assert np.min(held.phases[0].x[1]) >= 5.0 - 1e-6
    again = ocp.solve(prob, guess=held, reuse=first)
    assert again.success and again.objective == pytest.approx(ocp.solve(floored()).objective,
                                                             rel=1e-6)
    assert again.transcription is first.transcription
    assert held.transcription.solver is first.transcription.solver is again.transcription.solver


def test_bounds_hold_in_every_refinement_round():
    # The fastest descent takes 1.8016 s (Dymos); with the end time bounded to [3, 4] s the
    # optimum is tf = 3 s in the first round and in every refined one.
    r = ocp.solve(brachistochrone(ocp.Mesh.uniform(2, 4)), bounds=ocp.Bounds(
        tf={"descent": (3.0, 4.0)}), refine=ocp.Refinement(tolerance=1e-9, max_rounds=2))
    assert len(r.stats.rounds) > 1
    assert r.success and r.objective == pytest.approx(3.0, abs=1e-6)


def test_bounds_naming_an_unknown_phase_is_a_definition_error():
    with pytest.raises(ocp.ProblemDefinitionError, match="no phase named 'nowhere'"):
        ocp.solve(brachistochrone(), bounds=ocp.Bounds(tf={"nowhere": (1.0, 2.0)}))
    with pytest.raises(ocp.ProblemDefinitionError, match="no path constraint named 'floor'"):
        ocp.solve(brachistochrone(), bounds=ocp.Bounds(path={"floor": (0.0, 1.0)}))


def test_default_guess_continues_the_start_time_within_finite_bounds():
    from radarplan.planning.ocp.guess import DefaultGuess
    phase = ocp.Phase("b", ["x"], [], lambda x, u, t, p: x, t0=(0.0, 10.0), tf=(0.0, 20.0))
    assert DefaultGuess(phase, (2.5, {"x": 1.0})).t0 == 2.5
    assert DefaultGuess(phase, (12.0, {"x": 1.0})).t0 == 10.0   # clipped to the bound
    assert DefaultGuess(phase, None).t0 == 5.0                   # no previous phase: middle


def test_sol_refuses_phases_with_other_control_names():
    a = ocp.Phase("a", ["x"], ["u"], lambda x, u, t, p: u, initial={"x": 0.0}, t0=0.0, tf=1.0,
                  control_bounds={"u": (-1, 1)}, lagrange=lambda x, u, t, p: u[0] ** 2)
    b = ocp.Phase("b", ["x"], ["w"], lambda x, u, t, p: u, final={"x": 1.0}, t0=1.0, tf=2.0,
                  control_bounds={"w": (-2, 2)}, lagrange=lambda x, u, t, p: u[0] ** 2)
    r = ocp.solve(ocp.Problem([a, b]))
    assert r.success
    with pytest.raises(ocp.ProblemDefinitionError, match="phase 'b' has other"):
        r.sol([0.5, 1.5])
    # Each phase still answers for itself: x' = u with u constant 0.5 on [0, 2].
    assert r.phase("b").state([1.5])[0, 0] == pytest.approx(0.75, abs=1e-6)


def test_a_repeated_point_is_evaluated_once_and_a_new_one_afresh():
    from radarplan.planning.ocp.solve import LastValue
    x, p = ca.MX.sym("x", 3), ca.MX.sym("p")
    fn = ca.Function("g", [x, p], [ca.sumsqr(x) + p, 2 * x], ["x", "p"], ["f", "grad_f_x"])
    once = LastValue(fn)
    points = [([1.0, 2.0, 3.0], 0.5), ([1.0, 2.0, 3.0], 0.5), ([1.0, 2.0, 4.0], 0.5),
              ([1.0, 2.0, 4.0], 1.5), ([1.0, 2.0, 3.0], 0.5)]
    for xv, pv in points:
        f, g = once(xv, pv)
        assert float(f) == pytest.approx(sum(v * v for v in xv) + pv)
        assert np.asarray(g).ravel() == pytest.approx(2 * np.asarray(xv))
    assert (once.evaluations, once.repeats) == (4, 1)


def test_the_gradient_is_evaluated_once_per_iterate_with_fixed_variables():
    # The Brachistochrone's start is fixed: IPOPT asks for the gradient twice per iterate.
    r = ocp.solve(brachistochrone())
    once = r.transcription.last_gradient
    assert once.repeats >= r.stats.iterations - 1
    assert once.evaluations <= r.stats.iterations + 3
    assert r.objective == pytest.approx(1.8016031, rel=1e-5)


def test_round_stats_read_the_solvers_own_clock():
    r = ocp.solve(brachistochrone())
    st = r.stats.rounds[0]
    assert 0.0 < st.eval_s <= st.ipopt_s <= st.solve_s


def test_collocation_registry_and_mesh_halving():
    gauss, radau = ocp.METHODS["lg"], ocp.METHODS["lgr"]
    assert isinstance(gauss, ocp.Gauss) and isinstance(radau, ocp.Radau)
    support, colloc, _, w = gauss.scheme(2)
    # Two-point Gauss: +-1/sqrt(3), weights 1; the support adds the interval start.
    assert support == pytest.approx([-1.0, -1 / math.sqrt(3), 1 / math.sqrt(3)])
    assert list(colloc) == [1, 2] and w == pytest.approx([1.0, 1.0])
    support, colloc, _, w = radau.scheme(2)
    # Two-point Radau: -1 and 1/3, weights 1/2 and 3/2; the support adds +1.
    assert support == pytest.approx([-1.0, 1 / 3, 1.0]) and w == pytest.approx([0.5, 1.5])
    assert gauss.points_added(4) == 5 and radau.points_added(4) == 4
    mesh = ocp.Mesh((3, 5), (0.0, 0.4, 1.0)).halved_where([0.7])
    assert mesh == ocp.Mesh((3, 5, 5), (0.0, 0.4, 0.7, 1.0))


def test_refine_problem_says_when_nothing_changes():
    r = ocp.solve(lq(12))
    assert ocp.refine_problem(r.problem, r, ocp.Refinement(tolerance=1e-3)) is None
    finer = ocp.refine_problem(r.problem, r, ocp.Refinement(tolerance=1e-3), {"lq": [0.25]})
    assert finer.phases[0].mesh.breaks == (0.0, 0.5, 1.0)


def goddard(mesh):
    # The Goddard rocket in the COPS normalisation (h0 = m0 = g0 = 1): maximise the final
    # altitude; drag Dc v^2 exp(-hc (h - 1)), gravity 1/h^2, burn to 60 % of the mass.
    hc, mc, c, dc, t_max = 500.0, 0.6, 0.5, 310.0, 3.5

    def dyn(x, u, t, p):
        drag = dc * x[1] ** 2 * ca.exp(-hc * (x[0] - 1.0))
        return ca.vertcat(x[1], (u[0] - drag) / x[2] - 1.0 / x[0] ** 2, -u[0] / c)

    return ocp.Problem([ocp.Phase(
        "ascent", ["h", "v", "m"], ["T"], dyn,
        state_bounds={"h": (1.0, 2.0), "v": (0.0, 1.0), "m": (mc, 1.0)},
        control_bounds={"T": (0.0, t_max)}, initial={"h": 1.0, "v": 0.0, "m": 1.0},
        final={"m": mc}, t0=0.0, tf=(0.05, 1.0), mayer=lambda e, p: -e.xf[0], mesh=mesh)])


@pytest.mark.parametrize("method", ocp.METHODS)
def test_goddard_rocket_refines_to_the_published_altitude(method):
    # COPS (Dolan, More, Munson 2004) reports h_f = 1.01283.  The bang-singular-bang thrust
    # makes refinement work near the switches; it must converge, and no worse than a
    # uniform 10 x 10 mesh with fewer nodes.
    uniform = ocp.solve(goddard(ocp.Mesh.uniform(10, 10)), method, tolerance=1e-10)
    hp = ocp.solve(goddard(ocp.Mesh.uniform(4, 6)), method, tolerance=1e-10,
                   refine=ocp.Refinement(tolerance=1e-6, max_rounds=12))
    assert hp.success and hp.mesh_converged
    assert -hp.objective == pytest.approx(1.01283, rel=1e-5)
    assert -hp.objective == pytest.approx(-uniform.objective, rel=1e-6)
    assert sum(hp.stats.rounds[-1].nodes["ascent"]) < 100


def _coupled_problem(mayer):
    """Two phases, a decision and a fixed parameter, path constraints, integrals read by
    a Mayer cost, a boundary constraint and a link: every kind of term the assembly
    scatters."""
    def phase(name, t0):
        return ocp.Phase(
            name, ["x", "v"], ["f"],
            lambda x, u, t, p: ca.vertcat(x[1], u[0] * p[0] - p[1] * x[1] ** 2 + ca.sin(t)),
            control_bounds={"f": (-5, 5)}, t0=t0, tf=(0.5, 6.0),
            lagrange=lambda x, u, t, p: 0.1 * u[0] ** 2 * ca.cos(x[0]),
            integrals=lambda x, u, t, p: ca.vertcat(x[0] ** 2 * u[0], ca.exp(0.1 * x[1] * t)),
            path=[ocp.PathConstraint(lambda x, u, t, p: ca.vertcat(x[0] * x[1], u[0] + x[1]),
                                     -10.0, 10.0, "mix")],
            boundary=[ocp.BoundaryConstraint(lambda e, p: e.q[1] * e.xf[0] + e.tf * e.q[0],
                                             -50.0, 50.0, "q")],
            mayer=mayer, mesh=ocp.Mesh((3, 4), (0.0, 0.4, 1.0)))
    first = phase("a", 0.0)
    first.initial = {"x": 0.0, "v": 0.0}
    return ocp.Problem([first, phase("b", (0.5, 6.0))],
                       parameters=[ocp.Parameter("gain", 0.5, 2.0, 1.0),
                                   ocp.Parameter("drag", value=0.1)],
                       links=[ocp.Link("a", "b", lambda a, b, p: b.q[0] - a.q[1] * b.tf * p[0]
                                       * p[1] ** 2,
                                       -20.0, 20.0)])


def test_assembled_derivatives_match_casadi_on_the_whole_nlp():
    # The assembly's Jacobian, gradient and Hessian of the Lagrangian against CasADi
    # differentiating the whole NLP graph, at a random point and random multipliers.
    from radarplan.planning.ocp.collocation import METHODS
    from radarplan.planning.ocp.solve import _initial_vector
    from radarplan.planning.ocp.transcription import transcribe

    problem = _coupled_problem(lambda e, p: e.q[0] / (e.tf - e.t0) + e.tf * e.xf[1] ** 2)
    for method in ("lg", "lgr"):
        tr = transcribe(problem, METHODS[method], _initial_vector(problem, None))
        a, z, theta = tr.assembled, tr.nlp["x"], tr.nlp["p"]
        rng = np.random.default_rng(7)
        z0 = tr.to_scaled(tr.v0) + 0.05 * rng.normal(size=z.numel())
        lam, sigma = rng.normal(size=tr.lbg.size), 1.3
        whole = ca.Function("whole", [z, theta], [
            ca.jacobian(tr.nlp["g"], z), ca.gradient(tr.nlp["f"], z),
            ca.hessian(sigma * tr.nlp["f"] + ca.dot(ca.DM(lam), tr.nlp["g"]), z)[0]])
        drag = 0.37   # not the problem's own value: the parameter must reach every term
        jac, grad, hess = (m.full() for m in whole(z0, drag))
        assert np.allclose(a.jac_g(z0, drag)[1].full(), jac, rtol=1e-10, atol=1e-10)
        assert np.allclose(a.grad_f(z0, drag)[1].full().ravel(), grad.ravel(), rtol=1e-10,
                           atol=1e-10)
        assert np.allclose(a.hess_lag(z0, drag, sigma, lam).full(), np.triu(hess), rtol=1e-9,
                           atol=1e-9)
        assert not np.allclose(whole(z0, 0.1)[0].full(), jac)


def test_an_endpoint_cost_nonlinear_in_two_integrals_falls_back_to_whole_nlp_derivatives():
    # x' = 1 from 0 over T: int x = T^2/2 and int 1 = T; the cost (int x)(int 1) = T^3/2
    # with T >= 1 is least at T = 1: 0.5.  Its Hessian block is dense over the nodes, so
    # CasADi differentiates the NLP instead of the assembly.
    ph = ocp.Phase("p", ["x"], [], lambda x, u, t, p: 1.0, initial={"x": 0.0}, t0=0.0,
                   tf=(1.0, 10.0), integrals=lambda x, u, t, p: ca.vertcat(x[0], 1.0),
                   mayer=lambda e, p: e.q[0] * e.q[1])
    r = ocp.solve(ocp.Problem([ph]))
    assert r.transcription.assembled.hess_lag is None
    assert r.success and r.objective == pytest.approx(0.5, rel=1e-6)


def _gain_problem(gain_in_graph=None, nodes=8):
    """x' = k u from x(0) = 0 to x(1) = 1, least int u^2: u = 1/k, J = 1/k^2.  ``k`` is a
    fixed parameter (value 2), or the constant ``gain_in_graph``."""
    def rate(x, u, t, p):
        return (p[0] if gain_in_graph is None else gain_in_graph) * u[0]
    ph = ocp.Phase("p", ["x"], ["u"], rate, initial={"x": 0.0}, final={"x": 1.0}, t0=0.0,
                   tf=1.0, lagrange=lambda x, u, t, p: u[0] ** 2,
                   mesh=ocp.Mesh.uniform(1, nodes))
    return ocp.Problem([ph], parameters=[ocp.Parameter("k", value=2.0)])


def test_a_fixed_parameter_is_an_nlp_input_re_solved_with_new_values_without_a_build():
    cache = ocp.SolverCache()
    first = ocp.solve(_gain_problem(), cache=cache)
    assert first.success and first.objective == pytest.approx(0.25, rel=1e-8)
    assert first.parameters == {"k": 2.0} and not first.stats.reused
    again = ocp.solve(_gain_problem(), values={"k": 4.0}, cache=cache)
    assert again.success and again.objective == pytest.approx(1 / 16, rel=1e-8)
    assert again.parameters == {"k": 4.0} and again.stats.reused == 1
    assert cache.hits == 1 and len(cache) == 1
    with pytest.raises(ocp.ProblemDefinitionError, match="gain"):
        ocp.solve(_gain_problem(), values={"gain": 1.0})


def test_the_solver_cache_rebuilds_when_a_constant_in_the_graph_or_the_mesh_changes():
    cache = ocp.SolverCache()
    baked = ocp.solve(_gain_problem(gain_in_graph=2.0), cache=cache)
    other = ocp.solve(_gain_problem(gain_in_graph=3.0), cache=cache)
    finer = ocp.solve(_gain_problem(gain_in_graph=3.0, nodes=9), cache=cache)
    assert (baked.stats.reused, other.stats.reused, finer.stats.reused) == (0, 0, 0)
    assert other.objective == pytest.approx(1 / 9, rel=1e-8)
    assert finer.objective == pytest.approx(1 / 9, rel=1e-8)
    same = ocp.solve(_gain_problem(gain_in_graph=3.0, nodes=9), cache=cache)
    assert same.stats.reused == 1 and same.objective == pytest.approx(1 / 9, rel=1e-8)
    # Other bounds on the same structure (and scaling): re-solved, to the new optimum,
    # x(1) = 0.8: u = 0.4, J = 0.16.
    moved = _gain_problem(gain_in_graph=2.0)
    moved.phases[0].final = {"x": 0.8}
    shifted = ocp.solve(moved, cache=cache)
    assert shifted.stats.reused == 1 and shifted.objective == pytest.approx(0.16, rel=1e-8)
    # A bound that changes the scaling (the guess now spans 0 to 3): built afresh, so
    # that a re-used NLP is always the one a build would give.
    moved.phases[0].final = {"x": 3.0}
    far = ocp.solve(moved, cache=cache)
    assert far.stats.reused == 0 and far.objective == pytest.approx(2.25, rel=1e-8)


def test_a_portable_result_restores_in_another_process_to_the_same_trajectory():
    import pickle

    problem = _gain_problem()
    r = ocp.solve(problem, values={"k": 3.0}, method="lgr")
    assert r.success
    back = ocp.restore(problem, pickle.loads(pickle.dumps(r.portable())))
    for ph in ("p",):
        a, b = r.phase(ph), back.phase(ph)
        tt = np.linspace(a.t0, a.tf, 23)
        assert np.array_equal(a.state(tt), b.state(tt))
        assert np.array_equal(a.control(tt), b.control(tt))
        assert np.array_equal(a.costate, b.costate)
        assert a.layout.phase.mesh == b.layout.phase.mesh
    assert back.objective == r.objective and back.parameters == {"k": 3.0}
    assert back.status == r.status and back.transcription.method == "lgr"


def test_a_mesh_within_another_keeps_its_breaks_and_joins_slivers():
    other = [(0.0, 10.0, 5), (10.0, 20.0, 6), (20.0, 30.0, 7)]
    fallback = ocp.Mesh.uniform(2, 4)
    # [5, 25]: cut at 10 and 20, a quarter and three quarters of the way.
    mesh = ocp.mesh_within(other, 5.0, 25.0, fallback)
    assert mesh.nodes == (5, 6, 7) and mesh.breaks == pytest.approx((0.0, 0.25, 0.75, 1.0))
    # [9.9, 25]: the 0.1 s before 10 is 0.7 % of the span, joined to the next piece.
    mesh = ocp.mesh_within(other, 9.9, 25.0, fallback)
    assert mesh.nodes == (6, 7) and mesh.breaks == pytest.approx((0.0, 10.1 / 15.1, 1.0))
    assert ocp.mesh_within(other, 40.0, 50.0, fallback) == fallback


def test_a_solution_moved_onto_a_phase_cut_at_its_breaks_is_the_closed_form_at_the_nodes():
    r = ocp.solve(lq(6, intervals=4))
    old = [(k / 4, (k + 1) / 4, 6) for k in range(4)]   # lq's four intervals
    half = ocp.mesh_within(old, 0.5, 1.0, ocp.Mesh.uniform())
    assert half.nodes == (6, 6) and half.breaks == pytest.approx((0.0, 0.5, 1.0))
    phase = dataclasses.replace(r.problem.phases[0], t0=(0.0, 1.0), mesh=half, initial={})
    guess = r.guess_for(phase, 0.5, 1.0)
    assert guess.t[0] == pytest.approx(0.5) and guess.t[-1] == pytest.approx(1.0)
    # x = cosh(1 - t)/cosh(1), u = x' = -sinh(1 - t)/cosh(1) (see lq).
    x, u = guess.sample(phase, guess.t)
    assert x[0] == pytest.approx(np.cosh(1 - guess.t) / np.cosh(1), abs=1e-7)
    inner = (guess.t > 0.5) & (guess.t < 1.0)
    assert u[0][inner] == pytest.approx(-np.sinh(1 - guess.t[inner]) / np.cosh(1), abs=1e-5)


def test_a_point_laid_out_from_a_solution_is_that_solution_and_restarts_at_the_optimum():
    problem = brachistochrone()
    solved = ocp.solve(problem)
    shifted = dataclasses.replace(solved.phases[0])   # a point found another way
    laid = ocp.laid_out(problem, {"descent": shifted})
    assert laid.status is ocp.Status.UNSOLVED and not laid.success
    assert math.isnan(laid.objective)
    assert np.allclose(laid.phases[0].x, solved.phases[0].x, atol=1e-12)
    assert np.allclose(laid.phases[0].u, solved.phases[0].u, atol=1e-12)
    assert laid.phases[0].tf == pytest.approx(1.8016031, rel=1e-5)   # Dymos' optimum
    again = ocp.solve(problem, guess=laid)
    assert again.success and again.stats.iterations < solved.stats.iterations
    assert again.objective == pytest.approx(1.8016031, rel=1e-5)


_OPENBLAS_THREADS = """
import ctypes, pathlib
import radarplan
import casadi as ca
x = ca.SX.sym("x")
ca.nlpsol("s", "ipopt", {"x": x, "f": (x - 1) ** 2},
          {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})(x0=0)
lib = next(pathlib.Path(ca.__file__).parent.glob("libcasadi-tp-openblas.so*"))
print(ctypes.CDLL(str(lib)).openblas_get_num_threads())
"""


@pytest.mark.skipif((os.cpu_count() or 1) < 2 or not sys.platform.startswith("linux"),
                    reason="one core: OpenBLAS starts one thread anyway; the library name is Linux's")
@pytest.mark.parametrize(("user_setting", "threads"), [(None, "1"), ("2", "2")])
def test_ipopt_linear_algebra_runs_on_one_thread_unless_the_user_says(user_setting, threads):
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if user_setting is not None:
        env["OPENBLAS_NUM_THREADS"] = user_setting
    out = subprocess.run([sys.executable, "-c", _OPENBLAS_THREADS], env=env, check=True,
                         capture_output=True, text=True).stdout
    assert out.split()[-1] == threads
