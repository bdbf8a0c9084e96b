"""Gauss and Gauss-Radau nodes, weights, differentiation and interpolation (pure numpy)."""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre as leg


def lg_nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre-Gauss points and quadrature weights on (-1, 1)."""
    if n < 1:
        raise ValueError("need at least one node")
    return leg.leggauss(n)


def lgr_nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Legendre-Gauss-Radau points (including -1, excluding +1) and weights."""
    if n < 1:
        raise ValueError("need at least one node")
    if n == 1:
        return np.array([-1.0]), np.array([2.0])
    coeffs = np.zeros(n + 1)
    coeffs[n - 1] = coeffs[n] = 1.0  # P_{n-1} + P_n
    tau = np.sort(np.real(leg.legroots(coeffs)))
    tau[0] = -1.0
    # Newton polish of the interior roots: the companion eigenvalues lose digits for large n.
    d_coeffs = leg.legder(coeffs)
    for _ in range(3):
        tau[1:] -= leg.legval(tau[1:], coeffs) / leg.legval(tau[1:], d_coeffs)
    p_prev = leg.legval(tau, np.eye(n)[n - 1])
    weights = (1.0 - tau) / (n * n * p_prev**2)
    weights[0] = 2.0 / (n * n)
    return tau, weights


def barycentric_weights(points: np.ndarray) -> np.ndarray:
    diff = points[:, None] - points[None, :]
    np.fill_diagonal(diff, 1.0)
    w = 1.0 / np.prod(diff, axis=1)
    return w / np.max(np.abs(w))


def differentiation_matrix(points: np.ndarray) -> np.ndarray:
    """D[i, j] = L_j'(points[i]) for the Lagrange basis on ``points``."""
    b = barycentric_weights(points)
    diff = points[:, None] - points[None, :]
    np.fill_diagonal(diff, 1.0)
    d = (b[None, :] / b[:, None]) / diff
    np.fill_diagonal(d, 0.0)
    np.fill_diagonal(d, -d.sum(axis=1))
    return d


def interpolation_matrix(points: np.ndarray, query: np.ndarray) -> np.ndarray:
    """M such that ``values @ M.T`` evaluates the interpolating polynomial at ``query``."""
    query = np.atleast_1d(np.asarray(query, dtype=float))
    b = barycentric_weights(points)
    diff = query[:, None] - points[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-15)
    diff[exact] = 1.0
    terms = b[None, :] / diff
    m = terms / terms.sum(axis=1, keepdims=True)
    rows = np.any(exact, axis=1)
    m[rows] = exact[rows].astype(float)
    return m
