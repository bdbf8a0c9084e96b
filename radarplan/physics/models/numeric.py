"""Evaluate CasADi Functions on numpy sample arrays."""

from __future__ import annotations

import casadi as ca
import numpy as np


def evaluate(fn: ca.Function, *args: np.ndarray) -> list[np.ndarray]:
    """Call ``fn`` on samples stacked along the last axis; returns one array per output.

    Each argument has shape (n_in,) for one sample or (n_in, n_samples); CasADi maps
    the function over the columns.  Outputs come back as (n_out, n_samples) arrays,
    squeezed to (n_samples,) when the output is scalar.
    """
    cols = [np.atleast_2d(np.asarray(a, dtype=float)) for a in args]
    cols = [c.T if c.shape[0] != fn.size1_in(i) and c.shape[1] == fn.size1_in(i) else c
            for i, c in enumerate(cols)]
    n = max(c.shape[1] for c in cols)
    cols = [np.repeat(c, n, axis=1) if c.shape[1] == 1 else c for c in cols]
    out = fn.call([ca.DM(c) for c in cols])
    result = []
    for o in out:
        a = np.array(o.full())
        result.append(a[0] if a.shape[0] == 1 else a)
    return result
