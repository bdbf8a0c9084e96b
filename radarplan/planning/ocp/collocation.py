"""Collocation schemes behind the ``method`` string: Gauss (``lg``) and Radau (``lgr``).

A scheme says where an interval's state support points and collocation nodes lie, and
whether the interval's end state is a support point (Radau) or follows by quadrature
(Gauss, one extra constraint row per state).  Add a scheme: a subclass and an entry in
METHODS.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from radarplan.planning.ocp.nodes import differentiation_matrix, lg_nodes, lgr_nodes


class Collocation:
    name = ""
    # The interval's end state is given by quadrature of the dynamics, not collocated.
    end_by_quadrature = False

    def nodes(self, n: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def support(self, tau: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def collocated(self, n: int) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def scheme(self, n: int):
        """Support points, collocation indices, D rows and quadrature weights."""
        return _scheme(type(self), n)

    def points_added(self, n: int) -> int:
        """State points an interval of ``n`` nodes adds before the next interval's first."""
        return n + 1 if self.end_by_quadrature else n


class Gauss(Collocation):
    """State on -1 and the n LG points; the end state by quadrature."""

    name = "lg"
    end_by_quadrature = True

    def nodes(self, n):
        return lg_nodes(n)

    def support(self, tau):
        return np.concatenate([[-1.0], tau])

    def collocated(self, n):
        return np.arange(1, n + 1)


class Radau(Collocation):
    """State on the n LGR points and +1; no quadrature row (+1 is a support point)."""

    name = "lgr"

    def nodes(self, n):
        return lgr_nodes(n)

    def support(self, tau):
        return np.concatenate([tau, [1.0]])

    def collocated(self, n):
        return np.arange(0, n)


@lru_cache(maxsize=256)
def _scheme(cls: type[Collocation], n: int):
    scheme = cls()
    tau, w = scheme.nodes(n)
    support = scheme.support(tau)
    colloc = scheme.collocated(n)
    return support, colloc, differentiation_matrix(support)[colloc], w


METHODS: dict[str, Collocation] = {"lg": Gauss(), "lgr": Radau()}
