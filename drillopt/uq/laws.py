"""Maximum-entropy model of the random weight-on-hook (docs/model.md section 8, seed eqs. 24-37).

The hook load is the random variable

    W_0 = w_1 (1 - X) + w_2 X,    X in ]0, 1[,

with support ]w_1, w_2[ given by the case (:class:`drillopt.io.case.HookLoadSupport`). With the
available information (support ]0, 1[, mean, E{ln X} and E{ln(1 - X)} finite) the
maximum-entropy density of X is Beta(alpha, beta) (docs/model.md section 8, seed eqs. 24-37). With
the normalised mean and the dispersions

    x = (w_0 - w_1) / (w_2 - w_1),    delta = sigma / w_0,    delta_X = delta w_0 / (w_0 - w_1),

the parameters are

    alpha = (1 - x) / delta_X^2 - x,    beta = alpha (1/x - 1),

and the seed requires alpha > 2 and beta > 2 (so the density and its derivative vanish at both
ends of the support). The mean hook load is w_0 = w_2 - f_c with f_c the static bit force; the
dynamics see only the deviation W_0 - w_0 (:meth:`HookLoadBeta.deviation`).

Largest admissible dispersion (docs/model.md section 8, derived from seed eqs. 24-37). alpha > 2 and
beta > 2 read

    delta_X^2 < (1 - x) / (2 + x)            (alpha > 2),
    delta_X^2 < (1 - x)^2 / (x (3 - x))      (beta > 2),

and with sigma = delta_X (w_0 - w_1) = delta_X x (w_2 - w_1),

    sigma_max = (w_2 - w_1) sqrt(min(x^2 (1 - x) / (2 + x), x (1 - x)^2 / (3 - x))).

The beta bound is the binding one when x > 1/2, the alpha bound when x < 1/2. For the seed
(w_1 = 408 kN, w_2 = 1078 kN, w_0 = 978 kN, x = 57/67) sigma_max = (25/3) sqrt(57) kN
= 62.915 kN.

Random streams: realisation k of a study seeded with s draws its hook load first from
:func:`drillopt.uq.streams.realisation_rng` ``(s, k)``, whatever batch or worker computes it.

Quadrature: :meth:`HookLoadBeta.gauss_nodes`, by the Gauss-Jacobi rule of
:mod:`drillopt.uq.gauss_jacobi`.

All forces are in newtons.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt.uq.gauss_jacobi import beta_gauss_standardised
from drillopt.uq.streams import nonneg_int, realisation_rng

__all__ = [
    "HookLoadBeta",
    "alpha_beta_expressions",
    "beta_parameters",
    "max_sigma",
    "realisation_rng",
]

#: Value of the ``kind`` entry of :meth:`HookLoadBeta.to_dict`.
DICT_KIND = "hook_load_beta"

_REF = "docs/model.md section 8"


def _real(name: str, value: Any, unit: str = " N") -> float:
    """``value`` as a finite float, else a ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}: got {value!r}, expected a finite real number ({_REF})")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: got {v!r}{unit}, expected a finite number ({_REF})")
    return v


def _check_support(w1: float, w2: float, w0: float) -> None:
    """w_1 < w_2 and w_1 < w_0 < w_2 (docs/model.md section 8), with field-named errors."""
    if not w1 < w2:
        raise ValueError(f"w2: got {w2:.9g} N, expected > w1 = {w1:.9g} N ({_REF})")
    if not w1 < w0 < w2:
        raise ValueError(
            f"w0: got {w0:.9g} N, expected w1 < w0 < w2 with w1 = {w1:.9g} N, "
            f"w2 = {w2:.9g} N ({_REF})"
        )


def _max_sigma(w1: float, w2: float, w0: float) -> float:
    # docs/model.md section 8 (seed eqs. 24-37): alpha > 2 <=> sigma^2 < L^2 x^2 (1 - x) / (2 + x),
    # beta > 2 <=> sigma^2 < L^2 x (1 - x)^2 / (3 - x), L = w2 - w1. 1 - x is formed as
    # (w2 - w0) / L to avoid the cancellation of 1 - x when x is close to 1.
    span = w2 - w1
    x = (w0 - w1) / span
    y = (w2 - w0) / span
    return span * math.sqrt(min(x * x * y / (2.0 + x), x * y * y / (2.0 + y)))


def max_sigma(w1: float, w2: float, w0: float) -> float:
    """Supremum of the admissible standard deviation sigma of W_0 (N).

    From alpha > 2 and beta > 2 (docs/model.md section 8, seed eqs. 24-37), with
    x = (w0 - w1) / (w2 - w1):

        sigma_max = (w2 - w1) sqrt(min(x^2 (1 - x) / (2 + x), x (1 - x)^2 / (3 - x))).

    The first term is the alpha bound, the second the beta bound (binding when x > 1/2).

    Parameters
    ----------
    w1, w2 : float
        Support ]w1, w2[ of the hook load (N), w1 < w2.
    w0 : float
        Mean hook load (N), w1 < w0 < w2.

    Returns
    -------
    float
        sigma_max (N); every 0 < sigma < sigma_max is admissible. For the seed (408 kN, 1078 kN,
        978 kN) it is (25/3) sqrt(57) kN = 62915.29 N.

    Raises
    ------
    ValueError
        If an input is not finite, w1 >= w2, or w0 is outside ]w1, w2[.
    """
    w1, w2, w0 = _real("w1", w1), _real("w2", w2), _real("w0", w0)
    _check_support(w1, w2, w0)
    return _max_sigma(w1, w2, w0)


def beta_parameters(w1: float, w2: float, w0: float, sigma: float) -> tuple[float, float]:
    """Beta parameters (alpha, beta) of the hook load, without the alpha, beta > 2 check.

    docs/model.md section 8 (seed eqs. 24-37): x = (w0 - w1) / (w2 - w1),
    delta_X = sigma / (w0 - w1) (= delta w0 / (w0 - w1) with delta = sigma / w0),

        alpha = (1 - x) / delta_X^2 - x,    beta = alpha (1/x - 1).

    Then alpha / (alpha + beta) = x and Var X = x (1 - x) / (alpha + beta + 1) = (delta_X x)^2,
    i.e. E{W_0} = w0 and std W_0 = sigma.

    Parameters
    ----------
    w1, w2 : float
        Support ]w1, w2[ (N).
    w0 : float
        Mean (N), inside ]w1, w2[.
    sigma : float
        Standard deviation (N), > 0.

    Returns
    -------
    alpha, beta : float
        Either may be <= 2 (or negative) for too large a sigma; :class:`HookLoadBeta` rejects
        those.
    """
    w1, w2, w0 = _real("w1", w1), _real("w2", w2), _real("w0", w0)
    sigma = _real("sigma", sigma)
    _check_support(w1, w2, w0)
    if not sigma > 0.0:
        raise ValueError(f"sigma: got {sigma:.9g} N, expected > 0 ({_REF})")
    return alpha_beta_expressions(w1, w2, w0, sigma)


def alpha_beta_expressions(w1: float, w2: float, w0: float, sigma: float) -> tuple[float, float]:
    """:func:`beta_parameters` unchecked and arithmetic only (it also builds CasADi expressions)."""
    # docs/model.md section 8, seed eqs. 24-37; 1 - x is formed as (w2 - w0) / (w2 - w1), and
    # 1/x - 1 = (1 - x) / x = (w2 - w0) / (w0 - w1).
    span = w2 - w1
    x = (w0 - w1) / span
    y = (w2 - w0) / span
    delta_x = sigma / (w0 - w1)
    alpha = y / delta_x**2 - x
    beta = alpha * ((w2 - w0) / (w0 - w1))
    return alpha, beta


def _as_output(a: np.ndarray) -> float | np.ndarray:
    """A 0-d result as a Python float, otherwise the array."""
    return float(a) if a.ndim == 0 else a


@dataclass(frozen=True)
class HookLoadBeta:
    """Maximum-entropy (Beta) law of the weight-on-hook W_0 (docs/model.md section 8, seed eqs.
    24-37).

    W_0 = w1 (1 - X) + w2 X with X ~ Beta(alpha, beta); E{W_0} = w0, std W_0 = sigma.

    Parameters
    ----------
    w1, w2 : float
        Support ]w1, w2[ of W_0 (N); the seed's w_1 = 408 kN, w_2 = 1078 kN.
    w0 : float
        Mean hook load (N), w1 < w0 < w2; w0 = w2 - f_c (see :meth:`from_case`).
    sigma : float
        Standard deviation of W_0 (N), 0 < sigma < :func:`max_sigma` ``(w1, w2, w0)``, which is
        the condition alpha > 2 and beta > 2 of the seed.

    Raises
    ------
    ValueError
        If a field is not finite, w1 >= w2, w0 is outside ]w1, w2[, sigma <= 0 or sigma >=
        sigma_max (the message states sigma_max). Messages read "<field>: got <value>,
        expected <what>".

    Examples
    --------
    >>> law = HookLoadBeta(w1=408e3, w2=1078e3, w0=978e3, sigma=5e3)
    >>> round(law.alpha, 6), round(law.beta, 6)
    (1938.850746, 340.149254)
    """

    w1: float
    w2: float
    w0: float
    sigma: float

    def __post_init__(self) -> None:
        for name in ("w1", "w2", "w0", "sigma"):
            object.__setattr__(self, name, _real(name, getattr(self, name)))
        w1, w2, w0, sigma = self.w1, self.w2, self.w0, self.sigma
        _check_support(w1, w2, w0)
        if not sigma > 0.0:
            raise ValueError(f"sigma: got {sigma:.9g} N, expected > 0 ({_REF})")
        alpha, beta = alpha_beta_expressions(w1, w2, w0, sigma)
        if not (alpha > 2.0 and beta > 2.0):
            smax = _max_sigma(w1, w2, w0)
            raise ValueError(
                f"sigma: got {sigma:.9g} N for w0 = {w0:.9g} N, expected 0 < sigma < "
                f"{smax:.9g} N (alpha = {alpha:.6g}, beta = {beta:.6g} must both exceed 2; "
                f"{_REF})"
            )

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_delta(cls, w1: float, w2: float, w0: float, delta: float) -> HookLoadBeta:
        """The law with dispersion ``delta`` = sigma / w0 (docs/model.md section 8).

        Parameters
        ----------
        w1, w2, w0 : float
            As for the class (N); here w0 > 0 too, so that delta is a dispersion.
        delta : float
            Coefficient of variation of W_0, 0 < delta < max_sigma(w1, w2, w0) / w0.

        Raises
        ------
        ValueError
            As the constructor; a too-large delta is reported on ``delta``.
        """
        w1, w2, w0 = _real("w1", w1), _real("w2", w2), _real("w0", w0)
        delta = _real("delta", delta, unit="")
        _check_support(w1, w2, w0)
        if not w0 > 0.0:
            raise ValueError(f"w0: got {w0:.9g} N, expected > 0 for delta = sigma / w0 ({_REF})")
        dmax = _max_sigma(w1, w2, w0) / w0
        if not 0.0 < delta < dmax:
            raise ValueError(
                f"delta: got {delta:.9g} for w0 = {w0:.9g} N, expected 0 < delta < {dmax:.9g} "
                f"(alpha, beta > 2; {_REF})"
            )
        return cls(w1=w1, w2=w2, w0=w0, sigma=delta * w0)

    @classmethod
    def from_case(
        cls,
        case: Any,
        sigma: float | None = None,
        delta: float | None = None,
        bit_force: float | None = None,
    ) -> HookLoadBeta:
        """The law of a case: w1, w2 from ``case.hook_load``, w0 = w2 - f_c (docs/model.md section
        8).

        Parameters
        ----------
        case : drillopt.io.case.Case
            Supplies w1 = ``case.hook_load.minimum``, w2 = ``case.hook_load.maximum`` and
            f_c = ``case.operating_point.bit_force`` (N).
        sigma : float, optional
            Standard deviation of W_0 (N).
        delta : float, optional
            Dispersion sigma / w0. Exactly one of ``sigma`` and ``delta`` must be given.
        bit_force : float, optional
            f_c (N) overriding the case's; w0 = w2 - f_c must lie in ]w1, w2[,
            i.e. 0 < f_c < w2 - w1.

        Returns
        -------
        HookLoadBeta
            For the seed case ``ritto2009``: w1 = 408 kN, w2 = 1078 kN, w0 = 978 kN.
        """
        if (sigma is None) == (delta is None):
            raise ValueError(
                f"sigma, delta: got sigma = {sigma!r}, delta = {delta!r}, expected exactly one "
                "of them"
            )
        w1 = _real("case.hook_load.minimum", case.hook_load.minimum)
        w2 = _real("case.hook_load.maximum", case.hook_load.maximum)
        f_c = _real("bit_force", case.operating_point.bit_force if bit_force is None else bit_force)
        if w1 < w2 and not 0.0 < f_c < w2 - w1:
            raise ValueError(
                f"bit_force: got {f_c:.9g} N, expected 0 < f_c < w2 - w1 = {w2 - w1:.9g} N so "
                f"that w0 = w2 - f_c lies in ]w1, w2[ = ]{w1:.9g}, {w2:.9g}[ N ({_REF})"
            )
        w0 = w2 - f_c  # docs/model.md section 8: mean hook load
        if delta is not None:
            return cls.from_delta(w1, w2, w0, delta)
        return cls(w1=w1, w2=w2, w0=w0, sigma=sigma)

    # ------------------------------------------------------------------ parameters

    @property
    def x(self) -> float:
        """Normalised mean x = (w0 - w1) / (w2 - w1) = E{X} (docs/model.md section 8)."""
        return (self.w0 - self.w1) / (self.w2 - self.w1)

    @property
    def delta(self) -> float:
        """Dispersion delta = sigma / w0 of W_0 (docs/model.md section 8)."""
        return self.sigma / self.w0

    @property
    def delta_x(self) -> float:
        """delta_X = delta w0 / (w0 - w1) = sigma / (w0 - w1); docs/model.md section 8."""
        return self.sigma / (self.w0 - self.w1)

    @property
    def alpha(self) -> float:
        """alpha = (1 - x) / delta_X^2 - x (docs/model.md section 8, seed eqs. 24-37); > 2."""
        return alpha_beta_expressions(self.w1, self.w2, self.w0, self.sigma)[0]

    @property
    def beta(self) -> float:
        """beta = alpha (1/x - 1) (docs/model.md section 8, seed eqs. 24-37); > 2."""
        return alpha_beta_expressions(self.w1, self.w2, self.w0, self.sigma)[1]

    @property
    def mean(self) -> float:
        """E{W_0} = w0 (N)."""
        return self.w0

    @property
    def std(self) -> float:
        """Standard deviation of W_0, sigma (N)."""
        return self.sigma

    @property
    def max_sigma(self) -> float:
        """Supremum of the admissible sigma for this support and w0 (N); see :func:`max_sigma`."""
        return _max_sigma(self.w1, self.w2, self.w0)

    @property
    def scipy(self) -> Any:
        """The frozen ``scipy.stats.beta(alpha, beta, loc=w1, scale=w2 - w1)`` law of W_0."""
        a, b = alpha_beta_expressions(self.w1, self.w2, self.w0, self.sigma)
        from scipy import stats  # imported here: scipy.stats costs 0.3 s of import

        return stats.beta(a, b, loc=self.w1, scale=self.w2 - self.w1)

    # ------------------------------------------------------------------ law

    def pdf(self, w: float | np.ndarray) -> float | np.ndarray:
        """Density of W_0 at ``w`` (1/N); 0 outside ]w1, w2[ (docs/model.md section 8).

        p(w) = x'^(alpha-1) (1 - x')^(beta-1) / (B(alpha, beta) (w2 - w1)), x' = (w - w1)/(w2 - w1).
        With alpha, beta > 2 the density and its derivative vanish at w1 and w2.
        """
        return _as_output(np.asarray(self.scipy.pdf(np.asarray(w, dtype=float))))

    def cdf(self, w: float | np.ndarray) -> float | np.ndarray:
        """P(W_0 <= w), the regularised incomplete beta function I_x'(alpha, beta)."""
        return _as_output(np.asarray(self.scipy.cdf(np.asarray(w, dtype=float))))

    def quantile(self, p: float | np.ndarray) -> float | np.ndarray:
        """Inverse of :meth:`cdf` (the ppf): the w with P(W_0 <= w) = p (N).

        Parameters
        ----------
        p : float or array_like
            Probabilities in [0, 1]; 0 gives w1 and 1 gives w2.

        Raises
        ------
        ValueError
            If a p is outside [0, 1] or NaN.
        """
        pa = np.asarray(p, dtype=float)
        bad = ~((pa >= 0.0) & (pa <= 1.0))
        if np.any(bad):
            shown = pa[bad].ravel()[:5].tolist() if pa.ndim else float(pa)
            raise ValueError(f"p: got {shown!r}, expected probabilities in [0, 1]")
        return _as_output(np.asarray(self.scipy.ppf(pa)))

    ppf = quantile

    def deviation(self, w: float | np.ndarray) -> float | np.ndarray:
        """W_0 - w0, the part of the hook load the dynamics see (N; docs/model.md section 8).

        Sign convention: a positive deviation is a hook load above its mean, which lifts the
        string: the weight on bit is w2 - W_0 = f_c - (W_0 - w0), less than f_c.
        """
        return _as_output(np.asarray(w, dtype=float) - self.w0)

    # ------------------------------------------------------------------ sampling

    def sample(
        self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None
    ) -> float | np.ndarray:
        """Draws of W_0: ``w1 + (w2 - w1) rng.beta(alpha, beta, size)`` (N; docs/model.md section
        8).

        Parameters
        ----------
        rng : numpy.random.Generator
            The random stream. Integers are refused: use :func:`realisation_rng` or
            :meth:`sample_realisations` for seeded, per-realisation draws.
        size : int or tuple of int, optional
            Output shape; None gives a single float.

        Raises
        ------
        TypeError
            If ``rng`` is not a numpy.random.Generator.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError(
                f"rng: got {type(rng).__name__} {rng!r}, expected a numpy.random.Generator "
                "(np.random.default_rng(seed), or realisation_rng(seed, index) for the stream "
                "of one realisation)"
            )
        a, b = alpha_beta_expressions(self.w1, self.w2, self.w0, self.sigma)
        x = rng.beta(a, b, size=size)
        # W_0 = w1 (1 - X) + w2 X, docs/model.md section 8 (seed eqs. 24-37)
        return _as_output(np.asarray(self.w1 + (self.w2 - self.w1) * x))

    def sample_realisations(self, seed: int, indices: Iterable[int] | int) -> np.ndarray:
        """Hook load of each realisation k: the first draw of ``realisation_rng(seed, k)``.

        The value of realisation k depends only on (seed, k), not on the other indices asked
        for, their order, or the batch/worker computing them.

        Parameters
        ----------
        seed : int
            Study seed, >= 0.
        indices : iterable of int, or int
            Realisation indices k >= 0 (an int n means range(n)).

        Returns
        -------
        numpy.ndarray
            W_0 of each index (N), shape (len(indices),).
        """
        seed = nonneg_int("seed", seed)
        if isinstance(indices, numbers.Integral) and not isinstance(indices, bool):
            indices = range(nonneg_int("indices", indices))
        idx = [nonneg_int("index", k) for k in np.asarray(list(indices)).ravel().tolist()]
        a, b = alpha_beta_expressions(self.w1, self.w2, self.w0, self.sigma)
        x = np.array([realisation_rng(seed, k).beta(a, b) for k in idx], dtype=float)
        return self.w1 + (self.w2 - self.w1) * x

    # ------------------------------------------------------------------ quadrature

    def gauss_nodes(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """n-point Gauss rule (Gauss-Jacobi) of the law of W_0 (docs/model.md section 8).

        E{g(W_0)} ~ sum_i weights_i g(w_nodes_i), exact for polynomials of degree <= 2n - 1.

        Golub-Welsch on the Jacobi matrix of the orthonormal polynomials of the standardised
        variable Z = (W_0 - w0) / sigma = (X - x) / s_X, s_X^2 = alpha beta / ((alpha + beta)^2
        (alpha + beta + 1)). With c = alpha + beta (the shifted-Jacobi recurrence of the Beta
        law with its mean subtracted and divided by s_X, in closed form):

            a_k = -2 k (alpha - beta) (c + k - 1) sqrt(c + 1)
                  / ((c + 2k) (c + 2k - 2) sqrt(alpha beta)),               k = 0 .. n-1,
            b_k^2 = k (alpha + k - 1)/alpha (beta + k - 1)/beta c^2/(c + 2k - 2)^2
                    (c + 1)(c + k - 2) / ((c + 2k - 3)(c + 2k - 1)),        k = 1 .. n-1,

        (a_0 = 0, b_1 = 1, a_1 = skewness). Every factor is O(1), so the rule stays accurate for
        alpha, beta ~ 1e5 (sigma ~ 1 kN in the seed), where scipy.special.roots_jacobi
        overflows. Nodes are w0 + sigma z_i (z_i the eigenvalues), weights the squared first
        components of the eigenvectors.

        Parameters
        ----------
        n : int
            Number of nodes, >= 1.

        Returns
        -------
        w_nodes : numpy.ndarray
            Nodes in ]w1, w2[ (N), increasing, shape (n,).
        weights : numpy.ndarray
            Positive weights summing to 1, shape (n,).
        """
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ValueError(f"n: got {n!r}, expected an integer >= 1")
        n = int(n)
        z, weights = beta_gauss_standardised(self.alpha, self.beta, n)
        return self.w0 + self.sigma * z, weights

    def expectation(self, g: Callable[[np.ndarray], Any], n: int = 10) -> float | np.ndarray:
        """E{g(W_0)} by the n-point Gauss rule of :meth:`gauss_nodes` (docs/model.md section 8).

        Parameters
        ----------
        g : callable
            Vectorised: ``g(w_nodes)`` with w_nodes of shape (n,) returns shape (n,) or
            (n, ...) (the expectation is then taken along the first axis).
        n : int
            Number of nodes.

        Returns
        -------
        float or numpy.ndarray
        """
        nodes, weights = self.gauss_nodes(n)
        values = np.asarray(g(nodes), dtype=float)
        if values.ndim == 0 or values.shape[0] != n:
            raise ValueError(
                f"g: got output of shape {values.shape}, expected ({n}, ...) for {n} nodes "
                "(g must be vectorised)"
            )
        return _as_output(np.asarray(np.tensordot(weights, values, axes=(0, 0))))

    # ------------------------------------------------------------------ storage

    def to_dict(self) -> dict[str, Any]:
        """Plain data (str and float) for storing with results; inverse of :meth:`from_dict`."""
        return {
            "kind": DICT_KIND,
            "w1": self.w1,
            "w2": self.w2,
            "w0": self.w0,
            "sigma": self.sigma,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> HookLoadBeta:
        """The law stored by :meth:`to_dict` (validated as by the constructor).

        Raises
        ------
        ValueError
            On a wrong ``kind``, missing or unknown keys, or invalid values.
        """
        data = dict(data)
        kind = data.pop("kind", DICT_KIND)
        if kind != DICT_KIND:
            raise ValueError(f"kind: got {kind!r}, expected {DICT_KIND!r}")
        keys = ("w1", "w2", "w0", "sigma")
        missing = [k for k in keys if k not in data]
        unknown = sorted(set(data) - set(keys))
        if missing or unknown:
            raise ValueError(
                f"keys: got missing {missing}, unknown {unknown}, expected exactly {list(keys)} "
                "(and optionally 'kind')"
            )
        return cls(**{k: data[k] for k in keys})
