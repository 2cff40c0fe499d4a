"""The Gauss rule of the Beta law (Gauss-Jacobi) for the hook load (docs/model.md section 8).

Quadrature. :meth:`HookLoadBeta.gauss_nodes` is the Gauss rule of the Beta law (Gauss-Jacobi),
built by Golub-Welsch from the three-term recurrence of the orthonormal polynomials of the
standardised variable Z = (W_0 - w_0) / sigma. That recurrence is written in closed form with
O(1) coefficients, so it stays accurate when alpha and beta are large (sigma = 1 kN in the seed
gives alpha ~ 4.8e4). :func:`scipy.special.roots_jacobi` gives the same nodes there, but it
computes the weights' total 2^(a + b + 1) B(a + 1, b + 1) explicitly, which overflows to inf
once alpha + beta > ~2600 (sigma < ~4.66 kN in the seed), so its weights become inf/NaN.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import eigh_tridiagonal

__all__ = ["beta_gauss_standardised"]


def beta_gauss_standardised(alpha: float, beta: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss rule of Z = (X - E X) / std X, X ~ Beta(alpha, beta): nodes z and weights.

    Golub-Welsch on the closed-form Jacobi matrix of
    :meth:`drillopt.uq.laws.HookLoadBeta.gauss_nodes` (docs/model.md section 8, seed eqs. 24-37).
    """
    c = alpha + beta
    k = np.arange(n, dtype=float)
    diag = (
        -2.0
        * k
        * (alpha - beta)
        * (c + k - 1.0)
        * math.sqrt(c + 1.0)
        / ((c + 2.0 * k) * (c + 2.0 * k - 2.0) * math.sqrt(alpha * beta))
    )
    if n == 1:
        return diag.copy(), np.ones(1)
    j = k[1:]
    off2 = (
        j
        * ((alpha + j - 1.0) / alpha)
        * ((beta + j - 1.0) / beta)
        * (c / (c + 2.0 * j - 2.0)) ** 2
        * ((c + 1.0) / (c + 2.0 * j - 3.0))
        * ((c + j - 2.0) / (c + 2.0 * j - 1.0))
    )
    z, vec = eigh_tridiagonal(diag, np.sqrt(off2))
    weights = vec[0, :] ** 2
    return z, weights / weights.sum()
