"""The NLP's derivatives assembled from small functions instead of differentiating it whole.

Every nonlinear term of a transcribed problem is one *family*: a small SX function of a
few variables (one collocation node's state, control, end times and parameters; or one
phase's endpoints), evaluated at many index tuples of the decision vector.  Its Jacobian
and the Hessian of a weighted sum of its outputs are differentiated once, on the small
function, mapped over the tuples, and scattered into the NLP's sparse Jacobian and
Hessian by constant matrices built from the index maps.  An endpoint family may also read
*aggregates*, weighted sums of other families' outputs (a phase's integrals): the chain
rule through them is assembled the same way.  The rest of the NLP is linear in the
decision vector (differentiation matrices, continuity, durations) and enters as one
constant sparse matrix.  Nothing differentiates the whole graph.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.sparse as sp


@dataclass
class Family:
    """``fn(v, c, theta) -> out`` with ``v = [z-variables at idx[k], aggregates]``,
    constants ``consts[k]`` and the NLP's parameters ``theta`` (the same for all);
    output ``o`` of instance ``k`` adds ``coef * out`` to row ``row`` (a negative row is
    the objective) for every target ``(k, o, row, coef)``."""

    fn: ca.Function
    idx: np.ndarray
    consts: np.ndarray
    aggregates: tuple[int, ...] = ()
    targets: list = field(default_factory=list)

    @property
    def n(self) -> int:
        return self.idx.shape[0]

    def target(self, k, o, row, coef) -> None:
        arrays = np.broadcast_arrays(np.asarray(k), np.asarray(o), np.asarray(row),
                                     np.asarray(coef, dtype=float))
        self.targets.append(tuple(a.ravel() for a in arrays))

    def target_arrays(self):
        if not self.targets:
            return np.zeros(0, int), np.zeros(0, int), np.zeros(0, int), np.zeros(0)
        k, o, r, c = (np.concatenate(a) for a in zip(*self.targets, strict=True))
        return k.astype(int), o.astype(int), r.astype(int), c


@dataclass(frozen=True)
class Aggregate:
    """``sum coef * out[o]`` of instances ``k`` of family ``family`` (no aggregates)."""

    family: int
    k: np.ndarray
    o: np.ndarray
    coef: np.ndarray


def _triplets(m) -> tuple[np.ndarray, np.ndarray]:
    r, c = m.sparsity().get_triplet()
    return np.asarray(r, int), np.asarray(c, int)


def _nonzeros(m) -> ca.SX:
    return ca.vertcat(*m.nonzeros()) if m.nnz() else ca.SX(0, 1)


@dataclass
class _Local:
    """One family's derivatives on its own small function."""

    jac: ca.Function        # (v, c, theta) -> nonzeros of d out / d v
    jac_rows: np.ndarray
    jac_cols: np.ndarray
    hess: ca.Function       # (v, c, theta, mu) -> (upper-triangle nonzeros of d2(mu'out)/dv2,
    hess_rows: np.ndarray   #               d(mu'out)/d aggregates)
    hess_cols: np.ndarray
    # Nonlinear in two aggregates: a dense Hessian block over every node summed, which
    # the assembly leaves to CasADi's differentiation of the whole NLP.
    dense: bool = False


def _local(fn: ca.Function, n_var: int) -> _Local:
    v = ca.SX.sym("v", fn.size1_in(0))
    c = ca.SX.sym("c", fn.size1_in(1))
    theta = ca.SX.sym("theta", fn.size1_in(2))
    out = fn(v, c, theta)
    mu = ca.SX.sym("mu", out.numel())
    weighted = ca.dot(mu, out)
    jac = ca.jacobian(out, v)
    hess = ca.triu(ca.hessian(weighted, v)[0])
    jr, jc = _triplets(jac)
    hr, hc = _triplets(hess)
    grad_agg = ca.gradient(weighted, v)[n_var:]
    return _Local(ca.Function(f"{fn.name()}_jac", [v, c, theta], [_nonzeros(jac)]), jr, jc,
                  ca.Function(f"{fn.name()}_hess", [v, c, theta, mu],
                              [_nonzeros(hess), grad_agg]),
                  hr, hc, bool(np.any((hr >= n_var) & (hc >= n_var))))


def _dm(matrix) -> ca.DM:
    m = sp.csc_matrix(matrix)
    m.sum_duplicates()
    m.sort_indices()
    spars = ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
    return ca.DM(spars, m.data)


class _Scatter:
    """Entries ``(row, col) += coef * value`` collected, then one sparse matrix and the
    MX vector of its nonzeros (column-major), duplicates summed."""

    def __init__(self, n_rows: int, n_cols: int):
        self.n_rows, self.n_cols = n_rows, n_cols
        self.parts = []   # (rows, cols, coef, values MX, sources into values)

    def add(self, rows, cols, coef, values, sources) -> None:
        if len(rows):
            self.parts.append((np.asarray(rows, int), np.asarray(cols, int),
                               np.asarray(coef, float), values, np.asarray(sources, int)))

    def build(self, constant: sp.coo_matrix | None = None):
        rows = [p[0] for p in self.parts]
        cols = [p[1] for p in self.parts]
        if constant is not None:
            rows.append(constant.row)
            cols.append(constant.col)
        r = np.concatenate(rows) if rows else np.zeros(0, int)
        c = np.concatenate(cols) if cols else np.zeros(0, int)
        keys = c.astype(np.int64) * self.n_rows + r
        unique = np.unique(keys)
        spars = ca.Sparsity.triplet(self.n_rows, self.n_cols, (unique % self.n_rows).tolist(),
                                    (unique // self.n_rows).tolist())
        pos = np.searchsorted(unique, keys)
        nnz = unique.size
        total = ca.MX(nnz, 1)
        start = 0
        for rows_p, _cols, coef, values, sources in self.parts:
            here = pos[start:start + rows_p.size]
            start += rows_p.size
            width = values.numel()
            total = total + ca.mtimes(_dm(sp.csc_matrix((coef, (here, sources)),
                                                        shape=(nnz, width))), values)
        if constant is not None:
            fixed = np.zeros(nnz)
            np.add.at(fixed, pos[start:], constant.data)
            total = total + ca.DM(fixed)
        return spars, total


@dataclass
class Assembled:
    """The NLP as IPOPT calls it: f and g, the gradient, Jacobian and Hessian (None
    where the assembly does not cover a term: see ``_Local.dense``)."""

    f: ca.MX
    g: ca.MX
    grad_f: ca.Function | None = None
    jac_g: ca.Function | None = None
    hess_lag: ca.Function | None = None


@dataclass
class _Evaluated:
    """One family as the NLP evaluates it."""

    fam: Family
    local: _Local
    v: ca.MX            # inputs, one column per instance
    c: ca.DM
    out: ca.MX          # vec of outputs, instance-major
    scatter: ca.DM      # (n_g + 1) x (n * n_out): outputs -> rows (the last is the objective)


@dataclass
class _Summed:
    """One aggregate: the constant row selecting what it sums, its value, and its
    gradient as entries (cols, coef * values)."""

    family: int
    select: ca.DM
    value: ca.MX
    cols: np.ndarray
    coef: np.ndarray
    values: ca.MX       # the source family's Jacobian nonzeros the gradient is made of


def assemble(z: ca.MX, phys: ca.MX, theta: ca.MX, scale: np.ndarray, families: list[Family],
             aggregates: list[Aggregate], linear: ca.MX, row_scale: np.ndarray) -> Assembled:
    """f and g (``g = (linear + family targets) / row_scale``) and their derivatives in the
    scaled variables ``z`` (``phys = scale * z + shift``), with parameters ``theta``.
    An aggregate must sum a family listed before every family that reads it."""
    n_z, n_g = z.numel(), row_scale.size
    inv = 1.0 / np.append(row_scale, 1.0)
    lin_fn = ca.Function("linear", [z], [linear, ca.jacobian(linear, z)])
    b_lin, a_lin = lin_fn(ca.DM.zeros(n_z))
    a_lin = sp.diags(inv[:n_g]) @ (sp.csc_matrix(a_lin.sparse()) if a_lin.nnz()
                                   else sp.csc_matrix((n_g, n_z)))
    b_lin = np.asarray(b_lin).ravel() * inv[:n_g]

    lam, sigma = ca.MX.sym("lam_g", n_g), ca.MX.sym("lam_f")
    weights = ca.vertcat(lam, sigma)
    jac = _Scatter(n_g + 1, n_z)         # the objective's row n_g is the gradient
    hess = _Scatter(n_z, n_z)
    done: list[_Evaluated] = []
    summed: dict[int, _Summed] = {}
    for f_id, fam in enumerate(families):
        n_var, n_out = fam.idx.shape[1], fam.fn.size1_out(0)
        local = _local(fam.fn, n_var)
        v = ca.reshape(phys[fam.idx.ravel().tolist()], n_var, fam.n)
        if fam.aggregates:
            shared = ca.vertcat(*[summed[a].value for a in fam.aggregates])
            v = ca.vertcat(v, ca.repmat(shared, 1, fam.n))
        c = ca.DM(fam.consts.T) if fam.consts.size else ca.DM(0, fam.n)
        out = ca.vec(fam.fn.map(fam.n)(v, c, theta))
        jf = ca.vec(local.jac.map(fam.n)(v, c, theta)) if local.jac_rows.size else ca.MX(0, 1)
        nnz = local.jac_rows.size
        k, o, r, coef = fam.target_arrays()
        r = np.where(r < 0, n_g, r)
        coef = coef * inv[r]
        done.append(_Evaluated(fam, local, v, c, out, _dm(sp.csc_matrix(
            (coef, (r, k * n_out + o)), shape=(n_g + 1, fam.n * n_out)))))
        # Each target times each local Jacobian nonzero of its output.
        t_of, entry = _pairs(o, local.jac_rows)
        direct = local.jac_cols[entry] < n_var
        col = fam.idx[k[t_of[direct]], local.jac_cols[entry[direct]]]
        jac.add(r[t_of[direct]], col, coef[t_of[direct]] * scale[col], jf,
                k[t_of[direct]] * nnz + entry[direct])
        # Through an aggregate: (d out / d q) * (d q / d z).
        for t, e in zip(t_of[~direct], entry[~direct], strict=True):
            q = summed[fam.aggregates[local.jac_cols[e] - n_var]]
            jac.add(np.full(q.cols.size, r[t]), q.cols, coef[t] * q.coef,
                    jf[int(k[t] * nnz + e)] * q.values, np.arange(q.cols.size))
        for a_id, agg in enumerate(aggregates):
            if agg.family == f_id:
                select = _dm(sp.csc_matrix((agg.coef, (np.zeros(agg.k.size, int),
                                                       agg.k * n_out + agg.o)),
                                           shape=(1, fam.n * n_out)))
                t_agg, e_agg = _pairs(agg.o, local.jac_rows)
                cols = fam.idx[agg.k[t_agg], local.jac_cols[e_agg]]
                summed[a_id] = _Summed(f_id, select, ca.mtimes(select, out), cols,
                                       agg.coef[t_agg] * scale[cols],
                                       jf[(agg.k[t_agg] * nnz + e_agg).tolist()])

    g = ca.mtimes(_dm(a_lin), z) + ca.DM(b_lin)
    f = ca.MX(0.0)
    for ev in done:
        total = ca.mtimes(ev.scatter, ev.out)
        g, f = g + total[:n_g], f + total[n_g]
    if any(ev.local.dense for ev in done):
        return Assembled(f=f, g=g)
    # The Hessian, last family first: a family reading aggregates raises the weights of
    # the outputs they sum by d(mu'out)/dq, and those families come earlier.
    raised: list[list] = [[] for _ in done]   # per family: (selection row, MX weight)
    for f_id in range(len(done) - 1, -1, -1):
        ev = done[f_id]
        fam, local = ev.fam, ev.local
        n_var, n_out = fam.idx.shape[1], fam.fn.size1_out(0)
        mu = ca.mtimes(ev.scatter.T, weights)
        for select, w in raised[f_id]:
            mu = mu + ca.mtimes(select.T, w)
        if not local.hess_rows.size and not fam.aggregates:
            continue
        hz, grad_agg = local.hess.map(fam.n)(ev.v, ev.c, theta, ca.reshape(mu, n_out, fam.n))
        hz = ca.vec(hz)
        nh = local.hess_rows.size
        inst = np.repeat(np.arange(fam.n), nh)
        ent = np.tile(np.arange(nh), fam.n)
        hr, hc = local.hess_rows[ent], local.hess_cols[ent]
        both = hc < n_var    # the local triangle has rows <= cols: then hr < n_var too
        a, b = fam.idx[inst[both], hr[both]], fam.idx[inst[both], hc[both]]
        hess.add(np.minimum(a, b), np.maximum(a, b), scale[a] * scale[b], hz,
                 inst[both] * nh + ent[both])
        for i, e in zip(inst[~both], ent[~both], strict=True):
            var = fam.idx[i, local.hess_rows[e]]
            q = summed[fam.aggregates[local.hess_cols[e] - n_var]]
            # h (e_a g' + g e_a'), stored once per unordered pair: the diagonal twice.
            twice = np.where(q.cols == var, 2.0, 1.0)
            hess.add(np.minimum(q.cols, var), np.maximum(q.cols, var),
                     twice * q.coef * scale[var], hz[int(i * nh + e)] * q.values,
                     np.arange(q.cols.size))
        for j, a_id in enumerate(fam.aggregates):
            q = summed[a_id]
            raised[q.family].append((q.select, ca.sum2(grad_agg[j, :])))

    a_full = sp.vstack([a_lin, sp.csr_matrix((1, n_z))]).tocoo()
    jac_sp, jac_nz = jac.build(a_full)
    full = ca.sparsity_cast(jac_nz, jac_sp)
    hess_sp, hess_nz = hess.build()
    h = ca.sparsity_cast(hess_nz, hess_sp) if hess_sp.nnz() else ca.MX(n_z, n_z)
    p = theta
    return Assembled(
        f=f, g=g,
        grad_f=ca.Function("grad_f", [z, p], [f, ca.densify(full[n_g, :].T)], ["x", "p"],
                           ["f", "grad_f_x"]),
        jac_g=ca.Function("jac_g", [z, p], [g, full[:n_g, :]], ["x", "p"], ["g", "jac_g_x"]),
        hess_lag=ca.Function("hess_lag", [z, p, sigma, lam], [h],
                             ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]))


def _pairs(outputs: np.ndarray, jac_rows: np.ndarray):
    """(target, local nonzero) for every local Jacobian nonzero of each target's output."""
    by_out = {q: np.flatnonzero(jac_rows == q) for q in np.unique(outputs)}
    lengths = np.array([by_out[q].size for q in outputs], int)
    t_of = np.repeat(np.arange(outputs.size), lengths)
    entry = np.concatenate([by_out[q] for q in outputs]) if outputs.size else np.zeros(0, int)
    return t_of, entry.astype(int)
