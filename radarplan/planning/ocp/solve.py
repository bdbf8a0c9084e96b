"""Solve a transcribed problem with IPOPT, optionally refining the mesh, into a Result."""

from __future__ import annotations

import dataclasses
import enum
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from radarplan.planning.ocp.bounds import Bounds, scaled_bounds
from radarplan.planning.ocp.cache import SolverCache
from radarplan.planning.ocp.collocation import METHODS
from radarplan.planning.ocp.guess import DefaultGuess, Guess, pick
from radarplan.planning.ocp.mesh import Refinement, interval_errors, refine_problem
from radarplan.planning.ocp.problem import Problem, ProblemDefinitionError
from radarplan.planning.ocp.solution import PhaseSolution
from radarplan.planning.ocp.transcription import Transcription, layout_phase, transcribe


class Status(enum.Enum):
    CONVERGED = "converged"
    ACCEPTABLE = "acceptable"
    INFEASIBLE = "infeasible"
    ITERATION_LIMIT = "iteration_limit"
    TIME_LIMIT = "time_limit"
    STOPPED = "stopped"
    FAILED = "failed"
    UNSOLVED = "unsolved"   # a point laid out on the nodes, never handed to IPOPT


ACCEPT = "accept"   # what an iteration callback returns to stop at an acceptable iterate

_IPOPT_STATUS = {
    "Solve_Succeeded": Status.CONVERGED,
    "Solved_To_Acceptable_Level": Status.ACCEPTABLE,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.ITERATION_LIMIT,
    "Maximum_CpuTime_Exceeded": Status.TIME_LIMIT,
    "Maximum_WallTime_Exceeded": Status.TIME_LIMIT,
    "User_Requested_Stop": Status.STOPPED,
}


def status_from_ipopt(return_status: str, ipopt_success: bool) -> Status:
    status = _IPOPT_STATUS.get(return_status, Status.FAILED)
    if status in (Status.CONVERGED, Status.ACCEPTABLE) and not ipopt_success:
        return Status.FAILED
    return status


@dataclass(frozen=True)
class Build:
    """How the NLP's derivatives are built: ``assembled`` from each node function's own
    derivatives (``ocp.assembly``), or by CasADi differentiating the whole graph
    (``casadi``, kept to measure against); ``expand`` turns the functions IPOPT calls into
    SX (faster to evaluate, slower to build)."""

    derivatives: str = "assembled"
    expand: bool = False

    def __post_init__(self):
        if self.derivatives not in ("assembled", "casadi"):
            raise ProblemDefinitionError(f"Build: derivatives {self.derivatives!r} is not "
                                         "'assembled' or 'casadi'")


@dataclass
class RoundStats:
    """One NLP solve on one mesh."""

    round: int
    nodes: dict[str, list[int]]
    status: Status
    iterations: int
    build_s: float
    solve_s: float
    ipopt_s: float                # the solver's own clock (CasADi's t_wall_total)
    objective: float
    max_error: float | None = None
    n_variables: int = 0
    n_constraints: int = 0
    inf_pr: float | None = None   # IPOPT's last primal and dual infeasibility
    inf_du: float | None = None
    estimate_s: float = 0.0       # the mesh error estimate after the solve
    eval_s: float = 0.0           # of ipopt_s, spent evaluating the NLP's functions
    reused: bool = False          # the NLP came built (``reuse`` or a ``SolverCache``)
    kkt_nonzeros: int = 0         # the size of the linear system each iteration solves


@dataclass
class SolveStats:
    rounds: list[RoundStats] = field(default_factory=list)

    @property
    def build_s(self) -> float:
        return sum(r.build_s for r in self.rounds)

    @property
    def iterations(self) -> int:
        return sum(r.iterations for r in self.rounds)

    @property
    def wall_s(self) -> float:
        return sum(r.build_s + r.solve_s + r.estimate_s for r in self.rounds)

    @property
    def ipopt_s(self) -> float:
        return sum(r.ipopt_s for r in self.rounds)

    @property
    def reused(self) -> int:
        """Rounds whose NLP was not built for them."""
        return sum(r.reused for r in self.rounds)


@dataclass
class Result:
    status: Status
    message: str
    objective: float
    phases: list[PhaseSolution]
    parameters: dict[str, float]
    max_violation: float
    stats: SolveStats
    worst_constraint: str = ""
    errors: dict[str, np.ndarray] = field(default_factory=dict)
    mesh_converged: bool | None = None
    transcription: Transcription | None = None
    vector: np.ndarray | None = None        # the physical decision vector
    multipliers: np.ndarray | None = None   # constraint multipliers, physical rows

    @property
    def success(self) -> bool:
        return self.status in (Status.CONVERGED, Status.ACCEPTABLE)

    def portable(self) -> Saved:
        """This result with nothing of CasADi in it, to send to another process (see
        ``restore``)."""
        tr = self.transcription
        return Saved(tr.method, {ph.name: ph.mesh for ph in tr.problem.phases}, self.vector,
                     {ph.name: ph.costate for ph in self.phases},
                     np.array([self.parameters[p.name] for p in tr.problem.parameters
                               if p.fixed]),
                     {k: v for k, v in vars(self).items() if k in _SAVED_FIELDS})

    def phase(self, name: str) -> PhaseSolution:
        for ph in self.phases:
            if ph.name == name:
                return ph
        raise KeyError(name)

    @property
    def problem(self) -> Problem:
        """The problem this result solves (its meshes included)."""
        return self.transcription.problem

    def interval_errors(self) -> dict[str, np.ndarray]:
        """Phase name -> relative error estimate of each mesh interval (see ocp.mesh)."""
        if not self.errors:
            p = np.array(list(self.parameters.values()), dtype=float)
            self.errors = {ph.name: interval_errors(ph, lay.node_fn, p) for ph, lay in
                           zip(self.phases, self.transcription.layouts, strict=True)}
        return self.errors

    def guess_for(self, phase, t0: float, tf: float) -> Guess:
        """This solution as a guess for ``phase`` spanning [``t0``, ``tf``], sampled at
        that phase's own nodes (under this result's method): where its mesh breaks where
        this one's do, the guess is this solution at its nodes, not an interpolation."""
        lay = layout_phase(phase, METHODS[self.transcription.method], 0)
        tau = np.unique(np.concatenate([lay.tau_points, lay.tau_col]))
        t = t0 + (tau + 1.0) * (tf - t0) / 2.0
        x, u = self.sol(t)
        return Guess(t, x, u)

    def sol(self, t) -> tuple[np.ndarray, np.ndarray]:
        """States and controls at times ``t`` (phases must share state and control names;
        otherwise ask each phase, ``result.phase(name).state(t)``)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        first = self.phases[0]
        for ph in self.phases[1:]:
            if ph.states != first.states or ph.controls != first.controls:
                raise ProblemDefinitionError(
                    f"sol(): phase {ph.name!r} has other state or control names than "
                    f"{first.name!r}; sample each phase with result.phase(name)")
        x = np.empty((len(first.states), t.size))
        u = np.empty((len(first.controls), t.size))
        owner = np.searchsorted([ph.t0 for ph in self.phases[1:]], t, side="right")
        for i in np.unique(owner):
            mask = owner == i
            x[:, mask], u[:, mask] = self.phases[i].state(t[mask]), self.phases[i].control(t[mask])
        return x, u

    __call__ = sol


_SAVED_FIELDS = ("status", "message", "objective", "max_violation", "stats",
                 "worst_constraint", "mesh_converged")


@dataclass
class Saved:
    """What ``Result.portable`` keeps: the method, meshes, vectors and scalars."""

    method: str
    meshes: dict
    vector: np.ndarray
    costates: dict
    fixed: np.ndarray
    fields: dict


def restore(problem: Problem, saved: Saved) -> Result:
    """The ``Result`` of ``saved`` on ``problem``: a problem with the same phases, states
    and controls as the one it was solved on (the meshes come from ``saved``; the
    constraints may differ), laid out again, not solved."""
    phases = [dataclasses.replace(ph, mesh=saved.meshes[ph.name]) for ph in problem.phases]
    problem = dataclasses.replace(problem, phases=tuple(phases))
    tr = transcribe(problem, METHODS[saved.method], lambda layouts, p: saved.vector,
                    derivatives=False)
    params = _parameter_values(tr, saved.vector, saved.fixed)
    phases = _phase_solutions(tr, saved.vector)
    for ph in phases:
        ph.costate = saved.costates[ph.name]
    return Result(phases=phases, parameters=params, transcription=tr, vector=saved.vector,
                  **saved.fields)


def laid_out(problem: Problem, guess, method: str = "lg",
             values: Mapping[str, float] | None = None) -> Result:
    """``guess`` laid out on ``problem``'s nodes, not solved (status ``UNSOLVED``, no
    objective value): a point found another way, in the shape of a solve's result, to
    verify or to start from.  Nothing is differentiated."""
    tr = transcribe(problem, METHODS[method], _initial_vector(problem, guess),
                    derivatives=False)
    v = tr.v0
    return Result(status=Status.UNSOLVED, message="laid out, not solved",
                  objective=math.nan, phases=_phase_solutions(tr, v),
                  parameters=_parameter_values(tr, v, problem.fixed_values(values)),
                  max_violation=math.nan, stats=SolveStats(), transcription=tr, vector=v)


def solve(problem: Problem, method: str = "lg", guess=None, *,
          tolerance: float = 1e-8, max_iterations: int = 3000,
          max_wall_time_s: float | None = None, refine: Refinement | None = None,
          ipopt_options: Mapping | None = None, warm_start: bool = False,
          on_iteration: Callable[[dict], bool | None] | None = None,
          verbose: bool = False, build: Build | None = None, bounds: Bounds | None = None,
          reuse: Result | None = None, values: Mapping[str, float] | None = None,
          cache: SolverCache | None = None) -> Result:
    """Transcribe ``problem`` with ``method`` ('lg' Gauss or 'lgr' Radau) and solve it.

    ``guess`` is None, a dict of phase name -> ``Guess``, or a previous ``Result`` (any
    mesh).  With ``refine``, the mesh is refined and the problem re-solved, each round
    warm-started from the last, until the error estimate meets the tolerance or the
    rounds run out.  ``on_iteration`` receives the iteration number, objective and
    scaled constraint violation of every IPOPT iterate, and the NLP's ``kkt_nonzeros``
    (what the iteration's linear algebra works on); it may return True to stop, or
    ``ACCEPT`` to stop and have that iterate reported as ``Status.ACCEPTABLE`` (the
    caller's own termination test, as IPOPT's acceptable level is its own).
    ``bounds`` solves with other path-constraint and end-time bounds than the problem's;
    ``reuse``, a Result of this same ``problem`` object, re-solves its NLP without
    building it again (its scaling and IPOPT options stay those of the first solve).
    ``values`` overrides fixed parameters' values.  With ``cache``, an NLP of the same
    structure solved before (other bounds, fixed values or guess) is re-solved instead of
    built (see ``SolverCache``).
    """
    if method not in METHODS:
        raise ProblemDefinitionError(f"unknown method {method!r}; choose one of "
                                     f"{tuple(METHODS)}")
    options = dict(tol=tolerance, max_iter=max_iterations, print_level=5 if verbose else 0,
                   sb="yes", mu_strategy="adaptive")
    options.update(ipopt_options or {})
    # One budget for the whole refined run, not one per round; kept by the iteration
    # callback, since IPOPT's own wall limit is fixed when its NLP is built.
    deadline = None if max_wall_time_s is None else time.perf_counter() + max_wall_time_s
    fixed = problem.fixed_values(values)
    stats = SolveStats()
    current, result = problem, None
    rounds = refine.max_rounds if refine else 0
    for k in range(rounds + 1):
        run = _Run(METHODS[method], options, on_iteration, warm_start and k == 0,
                   build or Build(), bounds, fixed, deadline, cache)
        result = _solve_once(current, guess if k == 0 else result, run, stats, k,
                             reuse if k == 0 else None)
        if refine is None or not result.success:
            break
        t_est = time.perf_counter()
        worst = max(float(e.max()) for e in result.interval_errors().values())
        stats.rounds[-1].max_error = worst
        result.mesh_converged = worst <= refine.tolerance
        finer = None if result.mesh_converged or k == rounds else \
            refine_problem(current, result, refine)
        stats.rounds[-1].estimate_s = time.perf_counter() - t_est
        if finer is None or (deadline is not None and time.perf_counter() >= deadline):
            break
        current = finer
    result.stats = stats
    return result


def _initial_vector(problem: Problem, guess):
    """The physical initial point, built once the layouts are known."""

    def build(layouts, p_slice):
        n = p_slice.stop
        v = np.zeros(n)
        previous_end = None
        for lay in layouts:
            ph = lay.phase
            source = _guess_for(ph, guess, previous_end)
            t0, tf = source.times(ph)
            v[lay.t0], v[lay.tf] = t0, tf
            t_pts = t0 + (tf - t0) * (lay.tau_points + 1.0) / 2.0
            t_col = t0 + (tf - t0) * (lay.tau_col + 1.0) / 2.0
            x, _ = source.sample(ph, t_pts)
            _, u = source.sample(ph, t_col)
            v[lay.x] = np.asarray(x).T.ravel()
            v[lay.u] = np.asarray(u).T.ravel()
            previous_end = (tf, dict(zip(ph.states, np.asarray(x)[:, -1], strict=True)))
        for i, par in enumerate(p for p in problem.parameters if not p.fixed):
            if isinstance(guess, Result) and par.name in guess.parameters:
                v[p_slice.start + i] = guess.parameters[par.name]
            elif par.guess is not None:
                v[p_slice.start + i] = par.guess
            else:
                v[p_slice.start + i] = pick(par.lower, par.upper, 0.0)
        return v

    return build


def _guess_for(phase, guess, previous_end):
    if isinstance(guess, Result):
        try:
            return guess.phase(phase.name)
        except KeyError:
            pass
    elif isinstance(guess, Mapping) and phase.name in guess:
        g = guess[phase.name]
        if not isinstance(g, (Guess, PhaseSolution)):
            raise ProblemDefinitionError(f"guess for phase {phase.name!r} must be a Guess")
        return g
    elif guess is not None and not isinstance(guess, Mapping):
        raise ProblemDefinitionError("guess must be None, a dict of phase name -> Guess, "
                                     "or a previous Result")
    return DefaultGuess(phase, previous_end)


class _IterationCallback(ca.Callback):
    """Forwards IPOPT's iterates to a Python function (live progress, user stop)."""

    def __init__(self, n_x: int, lbg: np.ndarray, ubg: np.ndarray, labels: list[str], fn):
        ca.Callback.__init__(self)
        self.n_x, self.n_g, self.fn, self.iteration = n_x, lbg.size, fn, 0
        self.lbg, self.ubg, self.labels = lbg, ubg, labels
        self.construct("iteration_callback", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name in ("f",):
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.n_x)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.n_g)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        self.iteration += 1
        if self.fn is None:
            return [0]
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        excess = np.maximum(self.lbg - g, g - self.ubg)
        k = int(np.argmax(excess)) if excess.size else 0
        infeasibility = max(float(excess[k]), 0.0) if excess.size else 0.0
        stop = self.fn({"iteration": self.iteration,
                        "objective": float(arg[ca.nlpsol_out().index("f")]),
                        "infeasibility": infeasibility,
                        "worst": self.labels[k] if infeasibility > 0 else ""})
        return [1 if stop else 0]


class LastValue(ca.Callback):
    """``fn`` evaluated once per point: a call with the last call's inputs gets its
    outputs again.  IPOPT asks for the objective's gradient twice at every iterate where
    the NLP has fixed variables (their bound multipliers are rebuilt from it): 262
    evaluations for 129 iterations, 16 % of the evaluation time, on a full solve."""

    def __init__(self, fn: ca.Function):
        ca.Callback.__init__(self)
        self.fn, self.evaluations, self.repeats = fn, 0, 0
        # A buffer evaluates without allocating fn's work memory at every call.
        self._buffer, self._run = fn.buffer()
        self._args = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self._outs = [np.zeros(fn.nnz_out(i)) for i in range(fn.n_out())]
        for i, a in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self._outs):
            self._buffer.set_res(i, memoryview(r))
        self.construct(f"{fn.name()}_once", {})

    def get_n_in(self):
        return self.fn.n_in()

    def get_n_out(self):
        return self.fn.n_out()

    def get_name_in(self, i):
        return self.fn.name_in(i)

    def get_name_out(self, i):
        return self.fn.name_out(i)

    def get_sparsity_in(self, i):
        return self.fn.sparsity_in(i)

    def get_sparsity_out(self, i):
        return self.fn.sparsity_out(i)

    def eval(self, arg):
        values = [np.asarray(a.nonzeros(), dtype=float) for a in arg]
        # The buffer's inputs are the last point evaluated.
        if self.evaluations and all(
                np.array_equal(v, w) for v, w in zip(values, self._args, strict=True)):
            self.repeats += 1
        else:
            for dst, v in zip(self._args, values, strict=True):
                dst[:] = v
            self._run()
            self.evaluations += 1
        return [ca.DM(self.fn.sparsity_out(i), r.copy()) for i, r in enumerate(self._outs)]


@dataclass(frozen=True)
class _Run:
    """How every round of one ``solve`` call is transcribed and solved."""

    scheme: object
    options: dict
    on_iteration: Callable | None
    warm: bool
    build: Build
    bounds: Bounds | None
    fixed: np.ndarray
    deadline: float | None
    cache: SolverCache | None

    def key(self) -> tuple:
        """What, besides the NLP's structure, a built solver is made with."""
        return (self.scheme.name, self.warm, self.build, tuple(sorted(
            (k, repr(v)) for k, v in self.options.items())))


def _transcription(problem, guess, run: _Run, reuse):
    """A built transcription of ``problem``, the physical initial point, and whether the
    NLP was built before."""
    tr = reuse.transcription if reuse is not None else None
    if tr is not None and tr.problem is problem and tr.solver is not None:
        return tr, _initial_vector(problem, guess)(tr.layouts, tr.p), True
    laid = transcribe(problem, run.scheme, _initial_vector(problem, guess), derivatives=False)
    if run.cache is not None:
        built = run.cache.get((laid.structure_key, run.key()))
        if built is not None:
            return built.rebound(laid), laid.v0, True
    _build_solver(laid, run)
    if run.cache is not None:
        run.cache.put((laid.structure_key, run.key()), laid)
    return laid, laid.v0, False


def _build_solver(tr: Transcription, run: _Run) -> None:
    build = run.build
    a = tr.build_derivatives()
    # NaN warnings from trial points IPOPT then rejects are no news for the user.
    opts = {"expand": build.expand, "print_time": False, "record_time": True,
            "show_eval_warnings": False,
            "ipopt": dict(run.options)}
    if build.derivatives == "assembled" and a.hess_lag is not None:
        functions = {"grad_f": a.grad_f, "jac_g": a.jac_g, "hess_lag": a.hess_lag}
        if build.expand:
            functions = {k: f.expand() for k, f in functions.items()}
        tr.last_gradient = functions["grad_f"] = LastValue(functions["grad_f"])
        opts.update(functions)
    elif build.derivatives == "assembled":
        opts["expand"] = True   # what the assembly leaves out, CasADi differentiates
    # Always there, so that a solver built without a progress function can be re-solved
    # with one, and the deadline is kept on every re-solve.
    tr.callback = _IterationCallback(tr.n_variables, tr.lbg, tr.ubg, tr.g_labels, None)
    opts["iteration_callback"] = tr.callback
    if run.warm:
        opts["ipopt"].update(warm_start_init_point="yes", warm_start_bound_push=1e-6,
                             warm_start_mult_bound_push=1e-6, mu_init=1e-4)
    tr.solver = ca.nlpsol("ocp", "ipopt", tr.nlp, opts)
    tr.kkt_nonzeros = _kkt_nonzeros(tr)


def _kkt_nonzeros(tr: Transcription) -> int:
    a = tr.assembled
    if a is not None and a.jac_g is not None and a.hess_lag is not None:
        jac, hess = a.jac_g.sparsity_out(1), a.hess_lag.sparsity_out(0)
    else:
        jac = tr.solver.get_function("nlp_jac_g").sparsity_out(1)
        hess = tr.solver.get_function("nlp_hess_l").sparsity_out(0)
    lower = hess.nnz() if hess.is_tril() else _lower_nnz(hess)
    return int(jac.nnz() + lower + tr.n_variables + tr.lbg.size)


def _lower_nnz(sp: ca.Sparsity) -> int:
    rows, cols = sp.get_triplet()
    return int(np.count_nonzero(np.asarray(rows) >= np.asarray(cols)))


def _solve_once(problem, guess, run: _Run, stats, round_no, reuse=None):
    on_iteration = run.on_iteration
    t_build = time.perf_counter()
    tr, v0, reused = _transcription(problem, guess, run, reuse)
    lbx, ubx, lbg, ubg = scaled_bounds(tr, run.bounds)
    timed_out, accepted = [], []

    def watch(info):
        if run.deadline is not None and time.perf_counter() > run.deadline:
            timed_out.append(True)
            return True
        info["kkt_nonzeros"] = tr.kkt_nonzeros
        verdict = on_iteration(info) if on_iteration is not None else False
        if verdict == ACCEPT:
            accepted.append(True)
        return bool(verdict)

    tr.callback.lbg, tr.callback.ubg, tr.callback.iteration = lbg, ubg, 0
    tr.callback.labels, tr.callback.fn = tr.g_labels, watch
    z0 = np.clip(tr.to_scaled(v0), lbx, ubx)
    build_s = time.perf_counter() - t_build
    t_solve = time.perf_counter()
    out = tr.solver(x0=z0, p=run.fixed, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    solve_s = time.perf_counter() - t_solve
    st = tr.solver.stats()
    status = Status.TIME_LIMIT if timed_out else status_from_ipopt(
        st.get("return_status", "unknown"), bool(st.get("success")))
    if accepted and status == Status.STOPPED:
        status = Status.ACCEPTABLE   # IPOPT returns the iterate it was stopped at
    z = np.asarray(out["x"]).ravel()
    lam_g = np.asarray(out["lam_g"]).ravel() / np.where(tr.g_scale > 0, tr.g_scale, 1.0)
    g = np.asarray(out["g"]).ravel()
    result = _extract(tr, z, g, lam_g, float(out["f"]), status,
                      st.get("return_status", "unknown"), (lbx, ubx, lbg, ubg), run.fixed)
    ipopt_s = float(st.get("t_wall_total", solve_s))
    eval_s = sum(float(v) for k, v in st.items() if k.startswith("t_wall_nlp_"))
    stats.rounds.append(RoundStats(
        round=round_no, nodes={ph.name: list(ph.mesh.nodes) for ph in problem.phases},
        status=status, iterations=int(st.get("iter_count", 0)), build_s=build_s,
        solve_s=solve_s, ipopt_s=ipopt_s, eval_s=eval_s, objective=result.objective,
        n_variables=tr.n_variables, n_constraints=int(tr.lbg.size),
        inf_pr=_last(st, "inf_pr"), inf_du=_last(st, "inf_du"), reused=reused,
        kkt_nonzeros=tr.kkt_nonzeros))
    return result


def _last(stats: dict, key: str) -> float | None:
    values = stats.get("iterations", {}).get(key) or []
    return float(values[-1]) if values else None


def _extract(tr: Transcription, z, g, lam_g, objective, status, message, bounds,
             fixed: np.ndarray) -> Result:
    v = tr.to_physical(z)
    violation, worst = _max_violation(tr, z, g, *bounds)
    return Result(status=status, message=message, objective=objective,
                  phases=_phase_solutions(tr, v, lam_g),
                  parameters=_parameter_values(tr, v, fixed), max_violation=violation,
                  worst_constraint=worst, stats=SolveStats(), transcription=tr, vector=v,
                  multipliers=lam_g)


def _parameter_values(tr: Transcription, v: np.ndarray, fixed: np.ndarray) -> dict:
    decision, values = iter(v[tr.p]), iter(fixed)
    return {par.name: float(next(values) if par.fixed else next(decision))
            for par in tr.problem.parameters}


def _phase_solutions(tr: Transcription, v: np.ndarray, lam_g: np.ndarray | None = None):
    phases = []
    for lay in tr.layouts:
        ph = lay.phase
        t0, tf = float(v[lay.t0]), float(v[lay.tf])
        x = v[lay.x].reshape(lay.n_points, ph.n_x).T
        u = v[lay.u].reshape(lay.n_col, ph.n_u).T
        costate = None if lam_g is None else _costates(lay, lam_g)
        phases.append(PhaseSolution(
            name=ph.name, states=ph.states, controls=ph.controls, t0=t0, tf=tf,
            t=t0 + (tf - t0) * (lay.tau_points + 1.0) / 2.0, x=x,
            t_col=t0 + (tf - t0) * (lay.tau_col + 1.0) / 2.0, u=u, costate=costate,
            layout=lay))
    return phases


def _costates(lay, lam_g: np.ndarray) -> np.ndarray:
    """GPM costate mapping: lambda_i = -(Lambda_i / w_i + Lambda_F) at the nodes.

    Lambda are the defect multipliers (IPOPT's sign convention, L = f + lam' g) and
    Lambda_F the interval's quadrature multiplier (Gauss only); w_i are the phase-tau
    quadrature weights.
    """
    n_x = lay.phase.n_x
    lam_d = lam_g[lay.defect_rows].reshape(lay.n_col, n_x).T
    costate = -lam_d / lay.quad_weights[None, :]
    if lay.collocation.end_by_quadrature:
        lam_f = lam_g[lay.quad_rows].reshape(len(lay.intervals), n_x).T
        for k, iv in enumerate(lay.intervals):
            costate[:, iv.col] -= lam_f[:, k:k + 1]
    return costate


def _max_violation(tr: Transcription, z: np.ndarray, g: np.ndarray, lbx, ubx, lbg,
                   ubg) -> tuple[float, str]:
    """Largest bound or constraint violation, in physical units, and what it belongs to
    (``g``: the scaled constraint values IPOPT returned at ``z``)."""
    g = g * tr.g_scale
    lbg, ubg = lbg * tr.g_scale, ubg * tr.g_scale
    worst, label = 0.0, ""
    if g.size:
        excess = np.maximum(np.maximum(lbg - g, 0.0), np.maximum(g - ubg, 0.0))
        k = int(np.argmax(excess))
        if excess[k] > 0:
            worst, label = float(excess[k]), tr.g_labels[k]
    v, lo, hi = tr.to_physical(z), tr.to_physical(lbx), tr.to_physical(ubx)
    with np.errstate(invalid="ignore"):
        bound = float(np.nanmax(np.maximum(np.maximum(lo - v, 0.0), np.maximum(v - hi, 0.0))))
    if bound > worst:
        worst, label = bound, "variable bounds"
    return worst, label
