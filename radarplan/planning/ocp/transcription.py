"""Transcribe a multi-phase problem into one NLP over a flat, scaled decision vector.

Per phase the decision block is ``[t0, tf, X (n_x x M, column-major), U (n_u x C)]``;
static parameters come last; fixed parameters are the NLP's input ``p`` instead.
Physical values are ``scale * z + shift`` with scales taken from the bounds (or, where a
bound is infinite, from the initial guess) and rounded up to powers of two, so IPOPT sees
variables of order one; each dynamics defect is divided by its state's scale.

The nonlinear terms are small functions of one node's (or one phase end's) variables,
a phase's integrals the node quadrature of its integrands; their derivatives are
assembled from the index maps (``assembly.py``).  Where the state
and collocation points lie is the collocation scheme's (``collocation.py``).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from radarplan.planning.ocp.assembly import Aggregate, Assembled, Family, assemble
from radarplan.planning.ocp.collocation import Collocation
from radarplan.planning.ocp.nodes import interpolation_matrix
from radarplan.planning.ocp.problem import Endpoints, Phase, Problem, ProblemDefinitionError, as_interval


@dataclass(frozen=True)
class Interval:
    """One mesh interval of a phase: its nodes, and where its values sit in the phase."""

    n: int                  # collocation nodes
    tau0: float             # start, in phase tau on [-1, 1]
    length: float           # in phase tau
    support: np.ndarray     # state-point indices of the support points
    start: int              # state-point index of the interval's first point
    end: int                # state-point index of its last (the next interval's first)
    col: slice              # collocation-node indices
    d: np.ndarray           # differentiation rows, per unit of phase tau
    w: np.ndarray           # quadrature weights on the local [-1, 1]
    state_local: np.ndarray  # local points the state polynomial interpolates, end included
    state_points: np.ndarray  # their state-point indices
    control_local: np.ndarray  # local points of the collocation nodes

    def to_phase_tau(self, local):
        return self.tau0 + (np.asarray(local) + 1.0) * self.length / 2.0

    def to_local(self, tau):
        return 2.0 * (np.asarray(tau) - self.tau0) / self.length - 1.0


@dataclass
class PhaseLayout:
    """Where one phase's variables and constraints sit in the NLP, and its mesh geometry."""

    phase: Phase
    collocation: Collocation
    t0: int
    tf: int
    x: slice
    u: slice
    n_points: int
    n_col: int
    tau_points: np.ndarray          # phase tau in [-1, 1] of every state point
    tau_col: np.ndarray             # phase tau of every collocation node
    col_points: np.ndarray          # state-point index of every collocation node
    quad_weights: np.ndarray        # phase-tau quadrature weight of every collocation node
    intervals: list[Interval] = field(default_factory=list)
    defect_rows: slice = field(default_factory=lambda: slice(0))
    quad_rows: slice = field(default_factory=lambda: slice(0))
    node_fn: ca.Function | None = None
    n_path: int = 0
    path_sizes: list[int] = field(default_factory=list)

    n_q: int = 0

    @property
    def method(self) -> str:
        return self.collocation.name


@dataclass
class _Structure:
    """What the derivatives are assembled from (``Transcription.build_derivatives``)."""

    z: ca.MX
    phys: ca.MX
    theta: ca.MX
    families: list[Family]
    aggregates: list[Aggregate]
    linear: ca.MX
    digest: str          # what identifies the NLP's structure (see ``structure_key``)


@dataclass
class Transcription:
    problem: Problem
    method: str
    x_bounds: tuple[np.ndarray, np.ndarray]   # physical variable and row bounds
    g_bounds: tuple[np.ndarray, np.ndarray]
    scale: np.ndarray
    shift: np.ndarray
    g_scale: np.ndarray
    g_labels: list[str]
    v0: np.ndarray              # the physical initial point the scaling was taken from
    layouts: list[PhaseLayout]
    p: slice                    # the decision parameters
    structure: _Structure
    nlp: dict = field(default_factory=dict)
    assembled: Assembled | None = None
    solver: ca.Function | None = None   # the nlpsol built on it, kept for re-solves
    callback: object | None = None
    last_gradient: object | None = None   # kept alive beside the solver that calls it
    # Non-zeros of IPOPT's KKT matrix (Jacobian, Hessian's lower triangle, one diagonal
    # entry per variable and row): the size an iteration's linear algebra works on.
    kkt_nonzeros: int = 0

    @property
    def n_variables(self) -> int:
        return self.scale.size

    @property
    def lbx(self) -> np.ndarray:
        return (self.x_bounds[0] - self.shift) / self.scale

    @property
    def ubx(self) -> np.ndarray:
        return (self.x_bounds[1] - self.shift) / self.scale

    @property
    def lbg(self) -> np.ndarray:
        return self.g_bounds[0] / self.g_scale

    @property
    def ubg(self) -> np.ndarray:
        return self.g_bounds[1] / self.g_scale

    @property
    def structure_key(self) -> str:
        """Equal for two transcriptions whose NLPs differ only in bounds, fixed parameter
        values and the initial point: every nonlinear function as serialised SX (each
        constant it holds included), the index maps, the meshes, the rows and their
        labels, and the scaling (so a re-used NLP is exactly the one a build would give)."""
        return self.structure.digest

    def build_derivatives(self) -> Assembled:
        st = self.structure
        if self.assembled is None:
            self.assembled = assemble(st.z, st.phys, st.theta, self.scale, st.families,
                                      st.aggregates, st.linear, self.g_scale)
            self.nlp = {"x": st.z, "p": st.theta, "f": self.assembled.f,
                        "g": self.assembled.g}
        return self.assembled

    def rebound(self, other: Transcription) -> Transcription:
        """``other``'s problem, bounds and initial point on this one's built NLP (same
        ``structure_key``)."""
        return replace(self, problem=other.problem, x_bounds=other.x_bounds,
                       g_bounds=other.g_bounds, g_labels=other.g_labels, v0=other.v0,
                       layouts=other.layouts)

    def to_physical(self, z: np.ndarray) -> np.ndarray:
        return self.scale * np.asarray(z).ravel() + self.shift

    def to_scaled(self, v: np.ndarray) -> np.ndarray:
        return (np.asarray(v).ravel() - self.shift) / self.scale


def layout_phase(phase: Phase, scheme: Collocation, offset: int, n_q: int = 0) -> PhaseLayout:
    """Index maps and node geometry of one phase whose block starts at ``offset``."""
    breaks = 2.0 * np.asarray(phase.mesh.breaks) - 1.0
    tau_points, tau_col, col_points, quad_w, intervals = [], [], [], [], []
    start = 0
    for k, n in enumerate(phase.mesh.nodes):
        support, colloc, d, w = scheme.scheme(n)
        length = breaks[k + 1] - breaks[k]
        local_to_phase = breaks[k] + (support + 1.0) * length / 2.0
        support_idx = start + np.arange(n + 1)
        n_new = scheme.points_added(n)
        end = start + n_new
        tau_points.extend(local_to_phase[:n_new])
        tau_col.extend(local_to_phase[colloc])
        col_points.extend(support_idx[colloc])
        quad_w.extend(w * length / 2.0)
        state_local, state_points = support, support_idx
        if scheme.end_by_quadrature:
            state_local, state_points = np.append(support, 1.0), np.append(support_idx, end)
        intervals.append(Interval(
            n=n, tau0=float(breaks[k]), length=float(length), support=support_idx, start=start,
            end=end, col=slice(len(tau_col) - n, len(tau_col)), d=d * (2.0 / length), w=w,
            state_local=state_local, state_points=state_points, control_local=support[colloc]))
        start = end
    tau_points.append(1.0)
    n_points, n_col = start + 1, len(tau_col)
    x0 = offset + 2
    u0 = x0 + phase.n_x * n_points
    return PhaseLayout(
        phase=phase, collocation=scheme, t0=offset, tf=offset + 1,
        x=slice(x0, u0), u=slice(u0, u0 + phase.n_u * n_col), n_q=n_q,
        n_points=n_points, n_col=n_col, tau_points=np.asarray(tau_points),
        tau_col=np.asarray(tau_col), col_points=np.asarray(col_points),
        quad_weights=np.asarray(quad_w), intervals=intervals)


def node_function(phase: Phase, n_p: int) -> tuple[ca.Function, list[int], int]:
    """SX Function (x, u, t, p) -> (rate, running cost, path, integrands); path sizes;
    the number of integrands."""
    x, u = ca.SX.sym("x", phase.n_x), ca.SX.sym("u", phase.n_u)
    t, p = ca.SX.sym("t"), ca.SX.sym("p", n_p)
    rate = ca.vec(ca.SX(phase.dynamics(x, u, t, p)))
    if rate.numel() != phase.n_x:
        raise ProblemDefinitionError(f"phase {phase.name!r}: dynamics returned {rate.numel()} "
                                     f"values for {phase.n_x} states")
    cost = ca.SX(phase.lagrange(x, u, t, p)) if phase.lagrange else ca.SX(0.0)
    if cost.numel() != 1:
        raise ProblemDefinitionError(f"phase {phase.name!r}: lagrange must return a scalar")
    paths = [ca.vec(ca.SX(c.fn(x, u, t, p))) for c in phase.path]
    path = ca.vertcat(*paths) if paths else ca.SX(0, 1)
    integrand = ca.vec(ca.SX(phase.integrals(x, u, t, p))) if phase.integrals else ca.SX(0, 1)
    # User functions often repeat a subexpression (one model feeding a cost, a path
    # constraint and an integral); eliminating the copies shrinks every derivative.
    rate, cost, path, integrand = ca.cse([rate, cost, path, integrand])
    fn = ca.Function(f"node_{phase.name}", [x, u, t, p], [rate, cost, path, integrand],
                     ["x", "u", "t", "p"], ["rate", "cost", "path", "integrand"])
    return fn, [q.numel() for q in paths], integrand.numel()


def _sparse(matrix: np.ndarray) -> ca.DM:
    """A constant matrix with its zeros left out of the sparsity pattern: a dense DM
    would tie every defect to every node and bloat the Jacobian and Hessian."""
    return ca.sparsify(ca.DM(matrix))


def _bound_rows(values, n: int, label: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(values, dtype=float), (n,)) if np.ndim(values) == 0 else \
        np.asarray(values, dtype=float).ravel()
    if arr.size != n:
        raise ProblemDefinitionError(f"{label}: {arr.size} bounds for {n} constraint values")
    return arr


def power_of_two(values) -> np.ndarray:
    """The power of two at or above each value: a scale that multiplies exactly, and
    that neighbouring problems (another guess, another p_low) share, so that their NLPs
    are the same and a built one serves them all (``structure_key``)."""
    return np.exp2(np.ceil(np.log2(np.asarray(values, dtype=float))))


def _scale_from(lo, hi, guess_mag):
    """Affine scaling of one variable: the bounded range if finite, else the guess size."""
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    scale = power_of_two(np.where(finite, hi - lo, np.maximum(guess_mag, 1.0)))
    shift = np.where(finite, 0.5 * (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)), 0.0)
    return scale, shift


def _phase_scaling(lay: PhaseLayout, v0: np.ndarray, scale: np.ndarray, shift: np.ndarray):
    """One scale per state and control row, from its path bounds or the guess's size."""
    ph = lay.phase
    for sl, names, bounds, count in ((lay.x, ph.states, ph.state_bounds, lay.n_points),
                                     (lay.u, ph.controls, ph.control_bounds, lay.n_col)):
        if not names:
            continue
        lo, hi = ph.bounds_vector(bounds, names)
        mag = np.abs(v0[sl].reshape(count, len(names))).max(axis=0)
        s, c = _scale_from(lo, hi, mag)
        scale[sl], shift[sl] = np.tile(s, count), np.tile(c, count)
    span = max(abs(v0[lay.t0]), abs(v0[lay.tf]), abs(v0[lay.tf] - v0[lay.t0]))
    scale[lay.t0] = scale[lay.tf] = power_of_two(span) if span > 0 else 1.0


def transcribe(problem: Problem, scheme: Collocation, guess_physical,
               derivatives: bool = True) -> Transcription:
    """Build the NLP.  ``guess_physical(layouts, p_slice)`` returns the physical initial
    vector.  Without ``derivatives`` only its structure is laid out (enough for its
    ``structure_key``); ``build_derivatives`` finishes it."""
    n_p = len(problem.parameters)
    is_fixed = tuple(par.fixed for par in problem.parameters)
    decision = [par for par in problem.parameters if not par.fixed]
    layouts, offset = [], 0
    for phase in problem.phases:
        node_fn, path_sizes, n_q = node_function(phase, n_p)
        lay = layout_phase(phase, scheme, offset, n_q)
        lay.node_fn, lay.path_sizes = node_fn, path_sizes
        lay.n_path = sum(path_sizes)
        layouts.append(lay)
        offset = lay.u.stop
    p_slice = slice(offset, offset + len(decision))
    n_z = p_slice.stop
    lo, hi = np.full(n_z, -np.inf), np.full(n_z, np.inf)
    for lay in layouts:
        _variable_bounds(lay, lo, hi)
    for i, par in enumerate(decision):
        lo[p_slice.start + i], hi[p_slice.start + i] = par.lower, par.upper
    v0 = guess_physical(layouts, p_slice)
    scale, shift = np.ones(n_z), np.zeros(n_z)
    for lay in layouts:
        _phase_scaling(lay, np.clip(v0, lo, hi), scale, shift)
    for i, par in enumerate(decision):
        j = p_slice.start + i
        scale[j], shift[j] = _scale_from(np.array(par.lower), np.array(par.upper),
                                         np.array(abs(v0[j])))
    z = ca.MX.sym("z", n_z)
    theta = ca.MX.sym("p", n_p - len(decision))
    phys = z * ca.DM(scale) + ca.DM(shift)
    p_idx = np.arange(p_slice.start, p_slice.stop)
    cons = _Constraints()
    add = cons.add
    families: list[Family] = []
    aggregates: list[Aggregate] = []
    ends, phase_aggs = [], []
    for lay in layouts:
        ph = lay.phase
        xs = ca.reshape(phys[lay.x], ph.n_x, lay.n_points)
        node = _node_family(lay, p_idx, is_fixed)
        families.append(node)
        n_x, k_all = ph.n_x, np.arange(lay.n_col)
        lay.defect_rows, lay.quad_rows = _collocated(lay, scheme, xs, scale[lay.x][:n_x], node,
                                                     add, ph.name)
        if lay.n_path:
            sizes = list(zip(ph.path, lay.path_sizes, strict=True))
            lower, upper = (np.concatenate([_bound_rows(getattr(c, side), n, f"{ph.name} {c.name}")
                                            for c, n in sizes]) for side in ("lower", "upper"))
            mag = np.fmax(np.where(np.isfinite(lower), abs(lower), 0.0),
                          np.where(np.isfinite(upper), abs(upper), 0.0))
            pscale = power_of_two(np.where(mag > 0, mag, 1.0))
            names = [f"{ph.name} path {c.name}" for c, n in sizes for _ in range(n)]
            rows = add(None, np.tile(lower, lay.n_col), np.tile(upper, lay.n_col),
                       np.tile(pscale, lay.n_col), names * lay.n_col,
                       n=lay.n_col * lay.n_path)
            j_all = np.arange(lay.n_path)
            node.target(k_all[:, None], n_x + j_all[None, :],
                        rows.start + k_all[:, None] * lay.n_path + j_all[None, :], 1.0)
        node.target(k_all, n_x + lay.n_path, OBJECTIVE, lay.quad_weights)
        first_q = len(aggregates)
        aggregates.extend(Aggregate(len(families) - 1, k_all, np.full(lay.n_col, n_x + lay.n_path
                                                                      + 1 + m), lay.quad_weights)
                          for m in range(lay.n_q))
        lay_aggs = tuple(range(first_q, len(aggregates)))
        if ph.bound_between_nodes:
            us = ca.reshape(phys[lay.u], ph.n_u, lay.n_col)
            _between_node_bounds(lay, xs, us, scale, add)
        dur_lo, dur_hi = as_interval(ph.duration, f"phase {ph.name!r}: duration")
        tscale = max(scale[lay.t0], 1.0)
        add(phys[lay.tf] - phys[lay.t0], dur_lo, dur_hi, tscale, f"{ph.name} duration")
        ends.append(_end_indices(lay))
        phase_aggs.append(lay_aggs)
        if ph.mayer or ph.boundary:
            families.append(_endpoint_family(lay, ends[-1], p_idx, is_fixed, lay_aggs, add))
    _links(problem, layouts, ends, phys, p_idx, is_fixed, scale, add, families, phase_aggs)
    g_lo, g_hi, g_scale = cons.arrays()
    linear = ca.vertcat(*cons.g) if cons.g else ca.MX(0, 1)
    structure = _Structure(z, phys, theta, families, aggregates, linear,
                           _digest(problem, scheme.name, layouts, families, aggregates,
                                   cons.labels, is_fixed, (scale, shift, g_scale)))
    tr = Transcription(problem=problem, method=scheme.name, x_bounds=(lo, hi),
                       g_bounds=(g_lo, g_hi), scale=scale, shift=shift, g_scale=g_scale,
                       g_labels=cons.labels, v0=v0, layouts=layouts, p=p_slice,
                       structure=structure)
    if derivatives:
        tr.build_derivatives()
    return tr


def _digest(problem: Problem, method: str, layouts, families, aggregates, labels,
            is_fixed, scaling) -> str:
    """What ``Transcription.structure_key`` compares.  The linear rows are determined by
    the meshes, the variables, which of their bounds are finite (the rows between nodes),
    the row labels and the scaling; every nonlinear term by its family."""
    h = hashlib.sha256()

    def put(*items):
        for item in items:
            h.update(item if isinstance(item, bytes) else repr(item).encode())
            h.update(b"|")

    put(method, problem.link_phases, is_fixed, labels, *(a.tobytes() for a in scaling))
    for lay in layouts:
        ph = lay.phase
        put(ph.name, ph.states, ph.controls, ph.mesh, ph.bound_between_nodes)
        for bounds, names in ((ph.state_bounds, ph.states), (ph.control_bounds, ph.controls)):
            lo, hi = ph.bounds_vector(bounds, names)
            put(np.isfinite(lo).tobytes(), np.isfinite(hi).tobytes())
    for fam in families:
        k, o, r, c = fam.target_arrays()
        put(fam.fn.serialize(), fam.idx.tobytes(), np.asarray(fam.consts).tobytes(),
            fam.aggregates, k.tobytes(), o.tobytes(), r.tobytes(), c.tobytes())
    for agg in aggregates:
        put(agg.family, agg.k.tobytes(), agg.o.tobytes(), agg.coef.tobytes())
    return h.hexdigest()


OBJECTIVE = -1   # the target row of objective terms


def _collocated(lay: PhaseLayout, scheme: Collocation, xs, x_scale, node: Family, add,
                name: str) -> tuple[slice, slice]:
    """The defect rows (and Gauss end rows) of the states: their linear part here, the
    rates (the node family's first outputs) as targets."""
    n_x, k_all, s_all = xs.size1(), np.arange(lay.n_col), np.arange(xs.size1())
    d_big = np.zeros((lay.n_col, lay.n_points))
    for iv in lay.intervals:
        d_big[iv.col, iv.support] = iv.d
    defects = add(ca.mtimes(xs, _sparse(d_big.T)), 0.0, 0.0, np.tile(x_scale, lay.n_col),
                  f"{name} defects")
    node.target(k_all[:, None], s_all[None, :],
                defects.start + k_all[:, None] * n_x + s_all[None, :], -1.0)
    quad = slice(0)
    if scheme.end_by_quadrature:
        e_big = np.zeros((len(lay.intervals), lay.n_points))
        for m, iv in enumerate(lay.intervals):
            e_big[m, iv.start], e_big[m, iv.end] = -1.0, 1.0
        quad = add(ca.mtimes(xs, _sparse(e_big.T)), 0.0, 0.0,
                   np.tile(x_scale, len(lay.intervals)), f"{name} quadrature")
        for m, iv in enumerate(lay.intervals):
            node.target(k_all[iv.col][:, None], s_all[None, :],
                        quad.start + m * n_x + s_all[None, :], -(iv.w * iv.length / 2.0)[:, None])
    return defects, quad


def _theta(is_fixed) -> ca.SX:
    return ca.SX.sym("theta", sum(is_fixed))


def _user_parameters(decision, theta, is_fixed):
    """The problem's parameter column, in its order, from the decision ones and the
    fixed ones (``theta``, the NLP's input)."""
    parts, d, f = [], 0, 0
    for fixed in is_fixed:
        parts.append(theta[f] if fixed else decision[d])
        f, d = f + fixed, d + (not fixed)
    return ca.vertcat(*parts) if parts else ca.SX(0, 1)


def _node_family(lay: PhaseLayout, p_idx: np.ndarray, is_fixed) -> Family:
    """h * rate, path, h * running cost and h * integrands at one collocation node, from
    its state, control, the phase's end times and the parameters."""
    ph = lay.phase
    n_p = p_idx.size
    v = ca.SX.sym("v", ph.n_x + ph.n_u + 2 + n_p)
    tau, theta = ca.SX.sym("tau"), _theta(is_fixed)
    x, u = v[:ph.n_x], v[ph.n_x:ph.n_x + ph.n_u]
    t0, tf = v[ph.n_x + ph.n_u], v[ph.n_x + ph.n_u + 1]
    p = _user_parameters(v[ph.n_x + ph.n_u + 2:], theta, is_fixed)
    h = (tf - t0) / 2.0
    rate, cost, path, integrand = lay.node_fn(x, u, t0 + h * (tau + 1.0), p)
    out = ca.vertcat(h * rate, path, h * cost, h * integrand)
    fn = ca.Function(f"node_{ph.name}_nlp", [v, tau, theta], [out])
    k = np.arange(lay.n_col)
    idx = np.hstack([
        lay.x.start + lay.col_points[:, None] * ph.n_x + np.arange(ph.n_x)[None, :],
        lay.u.start + k[:, None] * ph.n_u + np.arange(ph.n_u)[None, :],
        np.full((lay.n_col, 1), lay.t0), np.full((lay.n_col, 1), lay.tf),
        np.tile(p_idx, (lay.n_col, 1))]).astype(int)
    return Family(fn, idx, lay.tau_col[:, None])


def _end_indices(lay: PhaseLayout) -> np.ndarray:
    """Decision-vector indices of a phase's t0, x0, tf and xf, in that order."""
    n_x = lay.phase.n_x
    first, last = lay.x.start, lay.x.start + (lay.n_points - 1) * n_x
    return np.concatenate([[lay.t0], first + np.arange(n_x), [lay.tf],
                           last + np.arange(n_x)]).astype(int)


def _endpoints(ends, q) -> Endpoints:
    n_x = (ends.numel() - 2) // 2
    return Endpoints(ends[0], ends[1:1 + n_x], ends[1 + n_x], ends[2 + n_x:], q)


def _endpoint_family(lay: PhaseLayout, end_idx: np.ndarray, p_idx, is_fixed, aggs,
                     add) -> Family:
    """A phase's boundary constraints and Mayer cost, from its endpoints and integrals."""
    ph = lay.phase
    n_e, n_p = end_idx.size, p_idx.size
    v, theta = ca.SX.sym("e", n_e + n_p + len(aggs)), _theta(is_fixed)
    e = _endpoints(v[:n_e], v[n_e + n_p:])
    p = _user_parameters(v[n_e:n_e + n_p], theta, is_fixed)
    values = [ca.vec(ca.SX(c.fn(e, p))) for c in ph.boundary]
    mayer = ca.SX(ph.mayer(e, p)) if ph.mayer else ca.SX(0.0)
    fn = ca.Function(f"ends_{ph.name}", [v, ca.SX.sym("c", 0), theta],
                     [ca.vertcat(*values, mayer)])
    fam = Family(fn, np.concatenate([end_idx, p_idx]).astype(int)[None, :], np.zeros((1, 0)),
                 aggregates=aggs)
    o = 0
    for c, val in zip(ph.boundary, values, strict=True):
        rows = add(None, _bound_rows(c.lower, val.numel(), f"{ph.name} {c.name}"),
                   _bound_rows(c.upper, val.numel(), f"{ph.name} {c.name}"), 1.0,
                   f"{ph.name} {c.name}", n=val.numel())
        fam.target(0, o + np.arange(val.numel()), np.arange(rows.start, rows.stop), 1.0)
        o += val.numel()
    fam.target(0, o, OBJECTIVE, 1.0)
    return fam


def _between_node_bounds(lay: PhaseLayout, xs, us, scale: np.ndarray, add) -> None:
    """Bound each interval's state and control polynomials between their nodes.

    Both are linear in the node values, so these are linear constraints: at the midpoints
    between consecutive state points, and for controls also at the interval ends.
    """
    ph = lay.phase
    x_lo, x_hi = ph.bounds_vector(ph.state_bounds, ph.states)
    u_lo, u_hi = ph.bounds_vector(ph.control_bounds, ph.controls)
    for values, lo, hi, row_scale, kind in (
            (xs, x_lo, x_hi, scale[lay.x][: ph.n_x], "state"),
            (us, u_lo, u_hi, scale[lay.u][: ph.n_u], "control")):
        rows = [k for k in range(lo.size) if np.isfinite(lo[k]) or np.isfinite(hi[k])]
        if not rows:
            continue
        blocks = [_check_matrix(lay, iv, kind) for iv in lay.intervals]
        blocks = [b for b in blocks if b is not None]
        if not blocks:
            continue
        m = np.vstack(blocks)
        n = m.shape[0]
        add(ca.mtimes(values[rows, :], _sparse(m.T)), np.tile(lo[rows], n), np.tile(hi[rows], n),
            np.tile(row_scale[rows], n), f"{ph.name} {kind} bounds between nodes")


def _check_matrix(lay: PhaseLayout, iv: Interval, kind: str) -> np.ndarray | None:
    """Rows evaluating one interval's polynomial at its check points, over all nodes."""
    if kind == "control":
        nodes, columns, width = iv.control_local, np.arange(lay.n_col)[iv.col], lay.n_col
        if nodes.size < 2:
            return None
        checks = np.concatenate([[-1.0], 0.5 * (nodes[1:] + nodes[:-1]), [1.0]])
    else:
        nodes, columns, width = iv.state_local, iv.state_points, lay.n_points
        checks = 0.5 * (nodes[1:] + nodes[:-1])
    checks = checks[~np.isin(checks, nodes)]
    m = np.zeros((checks.size, width))
    m[:, columns] = interpolation_matrix(nodes, checks)
    return m


class _Constraints:
    """Scaled constraint rows with their bounds, scales and labels."""

    def __init__(self):
        self.g, self.lbg, self.ubg, self.scales, self.labels = [], [], [], [], []
        self.rows = 0

    def add(self, expr, lower, upper, row_scale, label, n: int | None = None) -> slice:
        """Rows whose linear part (physical units) is ``expr``; rows of None have only
        the nonlinear terms families add to them (give their count ``n``, or bounds of
        that length)."""
        if expr is None:
            n = n if n is not None else np.asarray(lower).size
            expr = ca.MX(n, 1)
        expr = ca.vec(expr)
        n = expr.numel()
        row_scale = np.broadcast_to(np.asarray(row_scale, dtype=float), (n,))
        self.g.append(expr)
        what = label if isinstance(label, str) else label[0]
        self.lbg.append(_bound_rows(lower, n, what))
        self.ubg.append(_bound_rows(upper, n, what))
        self.scales.append(row_scale)
        self.labels.extend([label] * n if isinstance(label, str) else label)
        self.rows += n
        return slice(self.rows - n, self.rows)

    def arrays(self):
        """Physical lower and upper bounds, and the row scales."""
        if not self.g:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        return np.concatenate(self.lbg), np.concatenate(self.ubg), np.concatenate(self.scales)


def _links(problem, layouts, ends, phys, p_idx, is_fixed, scale, add, families, phase_aggs):
    """Continuity between consecutive phases (linear) and the problem's own links."""
    names = [ph.name for ph in problem.phases]
    if problem.link_phases:
        for a, b in zip(range(len(layouts) - 1), range(1, len(layouts)), strict=True):
            la, lb = layouts[a], layouts[b]
            pa, pb = la.phase, lb.phase
            add(phys[lb.t0] - phys[la.tf], 0.0, 0.0, max(scale[la.tf], 1.0),
                f"link {pa.name}->{pb.name} time")
            for j, s in enumerate(pa.states):
                if s in pb.states:
                    k = pb.states.index(s)
                    add(phys[ends[b][1 + k]] - phys[ends[a][2 + pa.n_x + j]], 0.0, 0.0,
                        scale[la.x][j], f"link {pa.name}->{pb.name} {s}")
    for link in problem.links:
        ia, ib = names.index(link.phase_a), names.index(link.phase_b)
        na, nb, n_p = ends[ia].size, ends[ib].size, p_idx.size
        qa, qb = layouts[ia].n_q, layouts[ib].n_q
        v, theta = ca.SX.sym("ends", na + nb + n_p + qa + qb), _theta(is_fixed)
        q0 = na + nb + n_p
        expr = ca.vec(ca.SX(link.fn(_endpoints(v[:na], v[q0:q0 + qa]),
                                    _endpoints(v[na:na + nb], v[q0 + qa:]),
                                    _user_parameters(v[na + nb:q0], theta, is_fixed))))
        label = f"link {link.phase_a}->{link.phase_b}"
        rows = add(None, _bound_rows(link.lower, expr.numel(), label),
                   _bound_rows(link.upper, expr.numel(), label), 1.0, label, n=expr.numel())
        fam = Family(ca.Function(f"link_{ia}_{ib}", [v, ca.SX.sym("c", 0), theta], [expr]),
                     np.concatenate([ends[ia], ends[ib], p_idx]).astype(int)[None, :],
                     np.zeros((1, 0)), aggregates=phase_aggs[ia] + phase_aggs[ib])
        fam.target(0, np.arange(expr.numel()), np.arange(rows.start, rows.stop), 1.0)
        families.append(fam)


def _variable_bounds(lay: PhaseLayout, lo: np.ndarray, hi: np.ndarray) -> None:
    ph = lay.phase
    t0 = as_interval(ph.t0, f"phase {ph.name!r}: t0")
    tf = as_interval(ph.tf, f"phase {ph.name!r}: tf")
    lo[lay.t0], hi[lay.t0] = t0
    lo[lay.tf], hi[lay.tf] = tf
    s_lo, s_hi = ph.bounds_vector(ph.state_bounds, ph.states)
    i_lo, i_hi = ph.bounds_vector(ph.initial, ph.states, (s_lo, s_hi))
    f_lo, f_hi = ph.bounds_vector(ph.final, ph.states, (s_lo, s_hi))
    x_lo = np.tile(s_lo[:, None], (1, lay.n_points))
    x_hi = np.tile(s_hi[:, None], (1, lay.n_points))
    x_lo[:, 0], x_hi[:, 0] = i_lo, i_hi
    x_lo[:, -1], x_hi[:, -1] = f_lo, f_hi
    lo[lay.x], hi[lay.x] = x_lo.T.ravel(), x_hi.T.ravel()
    c_lo, c_hi = ph.bounds_vector(ph.control_bounds, ph.controls)
    lo[lay.u] = np.tile(c_lo, lay.n_col)
    hi[lay.u] = np.tile(c_hi, lay.n_col)
