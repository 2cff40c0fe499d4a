"""The shared base, closed forms and Gauss rules of the laws of :mod:`drillopt.uq.maxent`.

- :class:`ScalarLaw`: what every law shares (Gauss-rule checks, expectations, the JSON-ready
  ``to_dict``/``from_dict``, scipy-backed pdf/cdf/quantile), with the input checks.
- The truncated exponential law p(x) ~ exp(lambda x) on [a, b] (Kapur 1989; Soize 2017 ch. 5),
  written in t = (x - c)/h in [-1, 1] (c, h the centre and half-width) with mu = lambda h:
  density mu e^(mu t) / (2 sinh mu), mean L(mu) = coth mu - 1/mu (the Langevin function),
  variance L'(mu) = 1/mu^2 - 1/sinh^2 mu, entropy ln(2 sinh mu / mu) - mu L(mu). Every formula
  is in an expm1/log1p form that neither overflows for large |mu| nor cancels for small |mu|
  (series below 0.1), so mu -> 0 is the uniform law continuously.
- Gauss rules by Golub-Welsch (Golub and Welsch 1969): the Gamma law's generalised
  Gauss-Laguerre rule from its closed-form recurrence, and the rule of any discretised measure
  by Stieltjes' procedure in its Lanczos form (Gautschi, *Orthogonal Polynomials: Computation
  and Approximation*, 2004, sec. 2.2), used for the truncated exponential.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import fields
from typing import Any, ClassVar

import numpy as np
from scipy import special
from scipy.linalg import eigvalsh_tridiagonal

__all__ = [
    "ScalarLaw",
    "as_output",
    "check_rng",
    "finite_real",
    "discrete_gauss",
    "gamma_gauss_standardised",
    "gauss_from_jacobi",
    "langevin",
    "langevin_variance",
    "truncexp_cdf_t",
    "truncexp_entropy_t",
    "truncexp_gauss",
    "truncexp_mean",
    "truncexp_mu",
    "truncexp_pdf_t",
    "truncexp_quantile_t",
]


def langevin(mu: float) -> float:
    """L(mu) = coth(mu) - 1/mu: the mean of t under the density ~ exp(mu t) on [-1, 1].

    Odd and increasing from -1 to 1, L(0) = 0. For |mu| < 0.1 the Bernoulli series
    mu/3 - mu^3/45 + 2 mu^5/945 - mu^7/4725 + 2 mu^9/93555 (the Laurent series of coth)
    replaces the cancelling difference.
    """
    m = abs(mu)
    if m < 0.1:
        m2 = m * m
        val = m * (1 / 3 - m2 * (1 / 45 - m2 * (2 / 945 - m2 * (1 / 4725 - m2 * 2 / 93555))))
    else:
        val = 1.0 / math.tanh(m) - 1.0 / m
    return math.copysign(val, mu)


def langevin_variance(mu: float) -> float:
    """L'(mu) = 1/mu^2 - 1/sinh^2(mu): the variance of t (the series' derivative for
    |mu| < 0.1; 1/sinh^2 m = 4 e^(-2m) / (1 - e^(-2m))^2 otherwise, without overflow)."""
    m = abs(mu)
    if m < 0.1:
        m2 = m * m
        return 1 / 3 - m2 * (1 / 15 - m2 * (2 / 189 - m2 * (1 / 675 - m2 * 18 / 93555)))
    return 1.0 / (m * m) - 4.0 * math.exp(-2.0 * m) / math.expm1(-2.0 * m) ** 2


def truncexp_mu(tau: float) -> float:
    """mu with L(mu) = tau, |tau| < 1: the standardised rate of the law of mean tau on [-1, 1].

    Brent's method on [0, 1/(1 - |tau|)] (L(1/(1 - tau)) > tau since coth > 1), relative
    tolerance 4 eps; mu = 0 at tau = 0 (the uniform). |tau| is capped at 1 - 1e-16.
    """
    from scipy.optimize import brentq

    t = min(abs(tau), 1.0 - 1e-16)
    if t == 0.0:
        return 0.0
    rtol = 4.0 * np.finfo(float).eps
    mu = brentq(lambda m: langevin(m) - t, 0.0, 1.0 / (1.0 - t), xtol=1e-300, rtol=rtol)
    return math.copysign(mu, tau)


def truncexp_mean(lower: float, upper: float, rate: float) -> float:
    """Mean c + h L(rate h) of the density ~ exp(rate x) on [lower, upper]."""
    c, h = 0.5 * (lower + upper), 0.5 * (upper - lower)
    return c + h * langevin(rate * h)


def _fraction(u: np.ndarray, nu: float) -> np.ndarray:
    """(1 - e^(-nu u)) / (1 - e^(-2 nu)): the mass within u of the heavy end (u/2 at nu = 0)."""
    return u / 2.0 if nu == 0.0 else np.expm1(-nu * u) / math.expm1(-2.0 * nu)


def truncexp_pdf_t(t: np.ndarray, mu: float) -> np.ndarray:
    """Density of t: |mu| e^(-|mu| d) / (1 - e^(-2|mu|)), d the distance from the heavy end
    (1/2 at mu = 0); 0 outside [-1, 1]."""
    nu = abs(mu)
    d = np.clip(np.where(mu > 0, 1.0 - t, 1.0 + t), 0.0, 2.0)
    scale = 0.5 if nu == 0.0 else nu / -math.expm1(-2.0 * nu)
    return np.where((t >= -1.0) & (t <= 1.0), scale * np.exp(-nu * d), 0.0)


def truncexp_cdf_t(t: np.ndarray, mu: float) -> np.ndarray:
    """P(T <= t): (e^(mu (t+1)) - 1)/(e^(2 mu) - 1), as e^(-mu (1-t)) fraction(1 + t) for mu > 0
    and fraction(1 + t) for mu <= 0 (accurate in both tails' relative sense at the light end)."""
    t = np.clip(t, -1.0, 1.0)
    nu = abs(mu)
    if mu <= 0:
        return _fraction(1.0 + t, nu)
    return np.exp(-nu * (1.0 - t)) * _fraction(1.0 + t, nu)


def truncexp_quantile_t(p: np.ndarray, mu: float) -> np.ndarray:
    """Inverse of :func:`truncexp_cdf_t`: t = -1 + u(p) (mu <= 0), t = 1 - u(1 - p) (mu > 0),
    with u(q) = -log1p(q expm1(-2|mu|))/|mu| (2q at mu = 0) the inverse of the fraction."""
    nu = abs(mu)

    def dist(q: np.ndarray) -> np.ndarray:
        if nu == 0.0:
            return 2.0 * q
        with np.errstate(divide="ignore"):  # q = 1 with e^(-2 nu) = 0: u = inf, clipped to 2
            return -np.log1p(q * math.expm1(-2.0 * nu)) / nu

    t = -1.0 + dist(p) if mu <= 0 else 1.0 - dist(1.0 - p)
    return np.clip(t, -1.0, 1.0)


def truncexp_entropy_t(mu: float) -> float:
    """Entropy of t: ln(2 sinh mu / mu) - mu L(mu) (ln 2 at mu = 0); 2 sinh nu = e^nu (1 - e^-2nu),
    and sinh(nu)/nu - 1 = nu^2/6 + nu^4/120 + nu^6/5040 + ... below 0.1."""
    nu = abs(mu)
    if nu < 0.1:
        nu2 = nu * nu
        log_sinhc = math.log1p(nu2 * (1 / 6 + nu2 * (1 / 120 + nu2 / 5040)))
        return math.log(2.0) + log_sinhc - nu * langevin(nu)
    return nu + math.log1p(-math.exp(-2.0 * nu)) - math.log(nu) - nu * langevin(nu)


def gauss_from_jacobi(diag: np.ndarray, off: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gauss rule of a probability measure from its Jacobi matrix (Golub and Welsch 1969).

    Nodes: the eigenvalues of the symmetric tridiagonal matrix (diag a_0..a_(n-1), off-diagonal
    b_1..b_(n-1)). Weights: the Christoffel numbers w_i = 1 / sum_k p_k(x_i)^2, with the
    orthonormal polynomials p_0 = 1, b_(k+1) p_(k+1) = (x - a_k) p_k - b_k p_(k-1) (Gautschi 2004
    ch. 1). They equal the squared first eigenvector components, but keep their relative
    accuracy where those are tiny (the outer nodes of a long-tailed law), which the eigenvectors
    do not: for the exponential law at n = 30 the eigenvector weights put E{X^59} off by 2e-4,
    the Christoffel numbers by 1e-14.
    """
    n = diag.size
    if n == 1:
        return diag.astype(float).copy(), np.ones(1)
    x = eigvalsh_tridiagonal(diag, off)
    p_prev, p = np.zeros_like(x), np.ones_like(x)
    total = np.ones_like(x)
    for k in range(n - 1):
        p_next = ((x - diag[k]) * p - (off[k - 1] * p_prev if k else 0.0)) / off[k]
        p_prev, p = p, p_next
        total += p * p
    w = 1.0 / total
    return x, w / w.sum()


def discrete_gauss(x: np.ndarray, w: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss rule of the discrete measure sum_i w_i delta(x_i) (sum w_i = 1, n <= x.size).

    Stieltjes' procedure in Lanczos form (Gautschi 2004 sec. 2.2): the vectors
    q_k(x_i) sqrt(w_i) of the orthonormal polynomials, each re-orthogonalised against the earlier
    ones, give the Jacobi matrix (a_k = <x q_k, q_k>, b_(k+1) = |residual|), then
    :func:`gauss_from_jacobi`.
    """
    q = np.zeros((n, x.size))
    q[0] = np.sqrt(w)
    diag, off = np.zeros(n), np.zeros(max(n - 1, 0))
    for k in range(n):
        r = x * q[k]
        diag[k] = q[k] @ r
        r -= diag[k] * q[k]
        if k:
            r -= off[k - 1] * q[k - 1]
        r -= q[: k + 1].T @ (q[: k + 1] @ r)
        if k < n - 1:
            off[k] = math.sqrt(r @ r)
            q[k + 1] = r / off[k]
    return gauss_from_jacobi(diag, off)


def truncexp_gauss(
    lower: float, upper: float, rate: float, n: int
) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss rule of the density ~ exp(rate x) on [lower, upper].

    :func:`discrete_gauss` on a discretisation exact to rounding for polynomials of degree
    2n - 1 times the weight: for |mu| <= 1 (mu = rate h) the (n + 20)-point Gauss-Legendre rule
    in t times e^(mu t) (the 40 extra degrees leave a Taylor remainder below 1/40!); otherwise,
    in the distance s = |mu| (1 -+ t) from the heavy end (weight e^(-s) on [0, 2|mu|]),
    (n + 12)-point Gauss-Legendre panels of length <= 1 up to min(2|mu|, T), T = 10 + the point
    beyond which the Gamma(2n) tail is below 1e-20 (what is cut is below rounding for every
    moment the rule must match). Nodes are mapped back without cancellation
    (x = upper - s h/|mu|, or lower + s h/|mu|).
    """
    c, h = 0.5 * (lower + upper), 0.5 * (upper - lower)
    mu = rate * h
    nu = abs(mu)
    if nu <= 1.0:
        t, w = special.roots_legendre(n + 20)
        w = w * np.exp(mu * t)
        t_k, w_k = discrete_gauss(t, w / w.sum(), n)
        return c + h * t_k, w_k
    top = min(2.0 * nu, float(special.gammainccinv(2 * n, 1e-20)) + 10.0)
    edges = np.linspace(0.0, top, max(1, math.ceil(top)) + 1)
    g, gw = special.roots_legendre(n + 12)
    half = 0.5 * np.diff(edges)[:, None]
    s = (0.5 * (edges[:-1] + edges[1:])[:, None] + half * g).ravel()
    w = (half * gw).ravel() * np.exp(-s)
    s_k, w_k = discrete_gauss(s, w / w.sum(), n)
    return (upper - s_k * h / nu if mu > 0 else lower + s_k * h / nu), w_k


def gamma_gauss_standardised(k: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Generalised Gauss-Laguerre rule of z = (S - k)/sqrt(k), S ~ Gamma(k, 1).

    The monic Laguerre recurrence of s^(k-1) e^(-s), alpha_j = 2j + k and
    beta_j = j (j + k - 1), standardised: a_j = 2j/sqrt(k), b_j = sqrt(j (j + k - 1)/k). Every
    entry is O(1) for any k, where ``scipy.special.roots_genlaguerre`` overflows once k > ~170;
    weights by :func:`gauss_from_jacobi`.
    """
    j = np.arange(n, dtype=float)
    return gauss_from_jacobi(2.0 * j / math.sqrt(k), np.sqrt(j[1:] * ((j[1:] + k - 1.0) / k)))


# ---------------------------------------------------------------------- input checks


def finite_real(label: str, value: Any) -> float:
    """``value`` as a finite float, else a ValueError naming ``label``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(
            f"{label}: got {value!r}, expected a finite real number (docs/uncertainty.md)"
        )
    return float(value)


def as_output(a: Any) -> float | np.ndarray:
    """A 0-d result as a Python float, otherwise the float array."""
    a = np.asarray(a, dtype=float)
    return float(a) if a.ndim == 0 else a


def check_rng(rng: Any) -> None:
    """TypeError naming ``rng`` unless it is a numpy.random.Generator."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng: got {type(rng).__name__} {rng!r}, expected a numpy.random.Generator "
            "(np.random.default_rng(seed) or drillopt.uq.realisation_rng(seed, index))"
        )


# ---------------------------------------------------------------------- common behaviour


class ScalarLaw:
    """What every law shares; each subclass gives mean, std, support, pdf, cdf, quantile,
    sample, entropy and ``_rule``."""

    kind: ClassVar[str] = ""

    @property
    def variance(self) -> float:
        """Var X = std^2."""
        return self.std**2

    def _scipy_call(self, method: str, x: Any) -> float | np.ndarray:
        return as_output(getattr(self.scipy, method)(np.asarray(x, dtype=float)))

    def pdf(self, x: Any) -> float | np.ndarray:
        """Density at ``x`` (0 outside the support)."""
        return self._scipy_call("pdf", x)

    def cdf(self, x: Any) -> float | np.ndarray:
        """P(X <= x)."""
        return self._scipy_call("cdf", x)

    def quantile(self, p: Any) -> float | np.ndarray:
        """The inverse of :meth:`cdf` (ppf); ``p`` in [0, 1]."""
        return self._scipy_call("ppf", self._probability(p))

    def ppf(self, p: Any) -> float | np.ndarray:
        """Alias of :meth:`quantile` (scipy's name)."""
        return self.quantile(p)

    def _probability(self, p: Any) -> np.ndarray:
        arr = np.asarray(p, dtype=float)
        if not np.all((arr >= 0.0) & (arr <= 1.0)):
            raise ValueError(f"{self.name}.p: got {p!r}, expected probabilities in [0, 1]")
        return arr

    def gauss(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """n-point Gauss rule of the law: E{f(X)} ~ sum weights_i f(nodes_i).

        Exact for polynomials of degree <= 2n - 1 (Golub and Welsch 1969); the rule of each law
        is given in its class docstring.

        Parameters
        ----------
        n : int
            Number of nodes, >= 1.

        Returns
        -------
        nodes : numpy.ndarray
            Increasing, inside the support, shape (n,).
        weights : numpy.ndarray
            Positive, summing to 1, shape (n,).
        """
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ValueError(f"n: got {n!r}, expected an integer >= 1")
        nodes, weights = self._rule(int(n))
        order = np.argsort(nodes)
        return np.asarray(nodes, dtype=float)[order], np.asarray(weights, dtype=float)[order]

    def expectation(self, f: Callable[[np.ndarray], Any], n: int = 10) -> float | np.ndarray:
        """E{f(X)} by the n-point rule of :meth:`gauss`; ``f`` vectorised over its first axis."""
        nodes, weights = self.gauss(n)
        values = np.asarray(f(nodes), dtype=float)
        if values.ndim == 0 or values.shape[0] != n:
            raise ValueError(f"f: got output of shape {values.shape}, expected ({n}, ...)")
        return as_output(np.tensordot(weights, values, axes=(0, 0)))

    def to_dict(self) -> dict[str, Any]:
        """Plain data (str and float): ``{"kind": ..., "name": ..., <stated fields>}``."""
        return {
            "kind": self.kind,
            **{f.name: getattr(self, f.name) for f in fields(self) if f.init},
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Any:
        """The law stored by :meth:`to_dict`, validated as by the constructor.

        Raises
        ------
        ValueError
            On a wrong ``kind`` or missing or unknown keys.
        """
        data = dict(data)
        kind = data.pop("kind", cls.kind)
        if kind != cls.kind:
            raise ValueError(f"kind: got {kind!r}, expected {cls.kind!r}")
        keys = [f.name for f in fields(cls) if f.init]
        required = [f.name for f in fields(cls) if f.init and f.name != "name"]
        missing = [k for k in required if k not in data]
        unknown = sorted(set(data) - set(keys))
        if missing or unknown:
            raise ValueError(
                f"keys: got missing {missing}, unknown {unknown}, expected {keys} (and 'kind')"
            )
        return cls(**data)
