"""Other bounds for an NLP already built: re-solve it without building it again.

A continuation (a constraint relaxed, then tightened; end times held, then freed) changes
only bounds, and building the NLP (its Jacobian and Hessian) costs as much as a solve of
moderate size: the bounds are swapped at call time instead.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from radarplan.planning.ocp.problem import ProblemDefinitionError
from radarplan.planning.ocp.transcription import Transcription


@dataclass(frozen=True)
class Bounds:
    """Bounds to solve with in place of the problem's own.

    ``path``: path constraint name -> (lower, upper), in every phase that has it;
    ``tf``: phase name -> (lower, upper) on its end time.
    """

    path: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    tf: Mapping[str, tuple[float, float]] = field(default_factory=dict)


def scaled_bounds(tr: Transcription, bounds: Bounds | None):
    """(lbx, ubx, lbg, ubg) of ``tr`` in its scaled variables, with ``bounds`` applied."""
    lbx, ubx, lbg, ubg = tr.lbx.copy(), tr.ubx.copy(), tr.lbg.copy(), tr.ubg.copy()
    if bounds is None:
        return lbx, ubx, lbg, ubg
    labels = np.asarray(tr.g_labels)
    for name, (lo, hi) in bounds.path.items():
        rows = np.flatnonzero(np.char.endswith(labels, f" path {name}"))
        if rows.size == 0:
            raise ProblemDefinitionError(f"Bounds: no path constraint named {name!r}")
        lbg[rows], ubg[rows] = lo / tr.g_scale[rows], hi / tr.g_scale[rows]
    by_name = {lay.phase.name: lay for lay in tr.layouts}
    for name, (lo, hi) in bounds.tf.items():
        if name not in by_name:
            raise ProblemDefinitionError(f"Bounds: no phase named {name!r} "
                                         f"(phases: {', '.join(by_name)})")
        j = by_name[name].tf
        lbx[j], ubx[j] = (lo - tr.shift[j]) / tr.scale[j], (hi - tr.shift[j]) / tr.scale[j]
    return lbx, ubx, lbg, ubg
