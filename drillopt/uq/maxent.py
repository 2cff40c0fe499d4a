"""Maximum-entropy laws of an uncertain scalar input, chosen by the information stated.

The maximum-entropy principle (Jaynes 1957; Kapur 1989; Soize, *Uncertainty Quantification*,
Springer 2017, ch. 5) takes, among all densities satisfying the available information, the one of
largest differential entropy H(p) = -int p ln p. The information -> law table
(docs/uncertainty.md):

- support [a, b] -> uniform (:class:`UniformLaw`);
- support [a, b], mean m -> p ~ exp(lambda x) on [a, b] (:class:`TruncatedExponentialLaw`);
- support ]0, inf[, mean m, E{ln X} finite -> Gamma(k = 1/cv^2, theta = m cv^2)
  (:class:`GammaLaw`);
- support ]a, b[, mean, E{ln(X - a)} and E{ln(b - X)} finite -> Beta(alpha, beta) on ]a, b[
  (:class:`BetaLaw`, the hook load's law).

For the last two the dispersion (cv, resp. std) is not itself a maximum-entropy constraint: the
log-moments are (Soize 2017 ch. 5; docs/model.md section 8 for the hook load), and the value of
the log-moment is fixed through the stated dispersion. With only "support, mean, std" the maximum
entropy law would be a truncated normal; tests/test_maxent.py shows it. :func:`maxent_law` picks
the law from the fields given.

Gauss rules: :meth:`gauss` gives n nodes and weights with E{f(X)} ~ sum w_i f(x_i), exact for
polynomials of degree <= 2n - 1 (Golub and Welsch 1969): Gauss-Legendre (uniform), generalised
Gauss-Laguerre (Gamma, closed-form Jacobi matrix of the standardised variable), Gauss-Jacobi
(Beta, :mod:`drillopt.uq.gauss_jacobi`) and, for the truncated exponential, the Lanczos form of
the discretised Stieltjes procedure (Gautschi, *Orthogonal Polynomials*, 2004, sec. 2.2) on a
composite Gauss-Legendre discretisation of its weight. The Gamma and truncated-exponential
weights are Christoffel numbers (:func:`drillopt.uq.maxent_rules.gauss_from_jacobi`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from scipy import special

from drillopt.uq.gauss_jacobi import beta_gauss_standardised
from drillopt.uq.laws import HookLoadBeta, alpha_beta_expressions
from drillopt.uq.maxent_rules import (
    ScalarLaw,
    as_output,
    check_rng,
    finite_real,
    gamma_gauss_standardised,
    langevin_variance,
    truncexp_cdf_t,
    truncexp_entropy_t,
    truncexp_gauss,
    truncexp_mu,
    truncexp_pdf_t,
    truncexp_quantile_t,
)

__all__ = [
    "LAW_KINDS",
    "BetaLaw",
    "GammaLaw",
    "MaxEntLaw",
    "TruncatedExponentialLaw",
    "UniformLaw",
    "law_from_dict",
    "maxent_law",
    "truncexp_rate",
]

_REF = "maximum entropy, Soize 2017 ch. 5; docs/uncertainty.md"


def _check_bounds(name: str, lower: float, upper: float) -> None:
    if not lower < upper:
        raise ValueError(
            f"{name}.support: got [{lower:.9g}, {upper:.9g}], expected lower < upper ({_REF})"
        )


def _check_mean_inside(name: str, lower: float, upper: float, mean: float) -> None:
    if not lower < mean < upper:
        raise ValueError(
            f"{name}.mean: got {mean:.9g}, expected lower < mean < upper with the support "
            f"[{lower:.9g}, {upper:.9g}] ({_REF})"
        )


@dataclass(frozen=True)
class UniformLaw(ScalarLaw):
    """Uniform law on [lower, upper]: the maximum-entropy law of a support only (Jaynes 1957).

    pdf 1/(b - a); mean (a + b)/2; std (b - a)/sqrt(12); entropy ln(b - a). scipy:
    ``scipy.stats.uniform(loc=a, scale=b - a)``. Gauss rule: Gauss-Legendre
    (:func:`scipy.special.roots_legendre`) mapped to [a, b].

    Parameters
    ----------
    lower, upper : float
        The support, lower < upper.
    name : str
        The input's name, used in messages.
    """

    lower: float
    upper: float
    name: str = "x"
    kind: ClassVar[str] = "uniform"

    def __post_init__(self) -> None:
        for f in ("lower", "upper"):
            object.__setattr__(self, f, finite_real(f"{self.name}.{f}", getattr(self, f)))
        _check_bounds(self.name, self.lower, self.upper)

    @property
    def support(self) -> tuple[float, float]:
        """(lower, upper)."""
        return (self.lower, self.upper)

    @property
    def mean(self) -> float:
        """(lower + upper) / 2."""
        return 0.5 * (self.lower + self.upper)

    @property
    def std(self) -> float:
        """(upper - lower) / sqrt(12)."""
        return (self.upper - self.lower) / math.sqrt(12.0)

    @cached_property
    def scipy(self) -> Any:
        """The frozen ``scipy.stats.uniform(loc=lower, scale=upper - lower)``."""
        from scipy import stats

        return stats.uniform(loc=self.lower, scale=self.upper - self.lower)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None) -> Any:
        """Draws ``rng.uniform(lower, upper, size)``; None gives a float."""
        check_rng(rng)
        return as_output(rng.uniform(self.lower, self.upper, size=size))

    def entropy(self) -> float:
        """Differential entropy ln(upper - lower)."""
        return math.log(self.upper - self.lower)

    def _rule(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        t, w = special.roots_legendre(n)
        return self.mean + 0.5 * (self.upper - self.lower) * t, w / w.sum()


def truncexp_rate(lower: float, upper: float, mean: float, name: str = "x") -> float:
    """Rate lambda of the maximum-entropy law of support [lower, upper] and mean ``mean``.

    The density is lambda exp(lambda x) / (exp(lambda upper) - exp(lambda lower)) (Kapur 1989;
    Soize 2017 ch. 5). With c, h the centre and half-width, lambda = mu / h where mu solves
    L(mu) = coth mu - 1/mu = (mean - c)/h (:func:`drillopt.uq.maxent_rules.truncexp_mu`);
    lambda = 0 (the uniform) at the midpoint, > 0 above it.

    Raises
    ------
    ValueError
        If lower >= upper or the mean is not strictly inside the support.
    """
    lower, upper = finite_real(f"{name}.lower", lower), finite_real(f"{name}.upper", upper)
    mean = finite_real(f"{name}.mean", mean)
    _check_bounds(name, lower, upper)
    _check_mean_inside(name, lower, upper, mean)
    c, h = 0.5 * (lower + upper), 0.5 * (upper - lower)
    return truncexp_mu((mean - c) / h) / h


@dataclass(frozen=True)
class TruncatedExponentialLaw(ScalarLaw):
    """The maximum-entropy law of a support [a, b] and a mean m (Kapur 1989; Soize 2017 ch. 5).

    p(x) = lambda exp(lambda x) / (exp(lambda b) - exp(lambda a)) on [a, b], with lambda
    (:attr:`rate`) solved from the mean (:func:`truncexp_rate`): lambda = 0 (the uniform) when
    m = (a + b)/2, lambda > 0 when m is above it. With t = (x - c)/h (c, h the centre and
    half-width) and mu = lambda h: mean c + h L(mu), L(mu) = coth mu - 1/mu; std
    h sqrt(1/mu^2 - 1/sinh^2 mu); entropy ln h + ln(2 sinh mu / mu) - mu L(mu); all in the
    stable forms of :mod:`drillopt.uq.maxent_rules` (no overflow for large |mu|, no cancellation
    as mu -> 0). ``scipy.stats.truncexpon`` is only the decaying law on [0, b] and is not used.
    Draws by inversion, ``quantile(rng.random(size))``. Gauss rule: Stieltjes/Lanczos on a
    discretisation of the weight (:func:`drillopt.uq.maxent_rules.truncexp_gauss`).

    Parameters
    ----------
    lower, upper : float
        Support, lower < upper.
    mean : float
        Stated mean, lower < mean < upper.
    name : str
        The input's name, used in messages.
    """

    lower: float
    upper: float
    mean: float
    name: str = "x"
    rate: float = field(init=False, repr=False, compare=False)
    kind: ClassVar[str] = "truncated_exponential"

    def __post_init__(self) -> None:
        for f in ("lower", "upper", "mean"):
            object.__setattr__(self, f, finite_real(f"{self.name}.{f}", getattr(self, f)))
        rate = truncexp_rate(self.lower, self.upper, self.mean, self.name)
        object.__setattr__(self, "rate", rate)

    @property
    def support(self) -> tuple[float, float]:
        """(lower, upper)."""
        return (self.lower, self.upper)

    def _frame(self) -> tuple[float, float, float]:
        """Centre c, half-width h and mu = rate h."""
        h = 0.5 * (self.upper - self.lower)
        return 0.5 * (self.lower + self.upper), h, self.rate * h

    @property
    def std(self) -> float:
        """h sqrt(1/mu^2 - 1/sinh^2 mu)."""
        _, h, mu = self._frame()
        return h * math.sqrt(langevin_variance(mu))

    def pdf(self, x: Any) -> float | np.ndarray:
        """Density at ``x`` (0 outside the support)."""
        c, h, mu = self._frame()
        return as_output(truncexp_pdf_t((np.asarray(x, dtype=float) - c) / h, mu) / h)

    def cdf(self, x: Any) -> float | np.ndarray:
        """P(X <= x)."""
        c, h, mu = self._frame()
        return as_output(truncexp_cdf_t((np.asarray(x, dtype=float) - c) / h, mu))

    def quantile(self, p: Any) -> float | np.ndarray:
        """The inverse of :meth:`cdf`; ``p`` in [0, 1]."""
        c, h, mu = self._frame()
        return as_output(c + h * truncexp_quantile_t(self._probability(p), mu))

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None) -> Any:
        """Draws by inversion, ``quantile(rng.random(size))``; None gives a float."""
        check_rng(rng)
        return self.quantile(rng.random(size=size))

    def entropy(self) -> float:
        """ln h + ln(2 sinh mu / mu) - mu L(mu) (ln(upper - lower) at mu = 0)."""
        _, h, mu = self._frame()
        return math.log(h) + truncexp_entropy_t(mu)

    def _rule(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        return truncexp_gauss(self.lower, self.upper, self.rate, n)


@dataclass(frozen=True)
class GammaLaw(ScalarLaw):
    """Gamma law of a positive input of mean m and coefficient of variation cv (Soize 2017
    ch. 5: support ]0, inf[, the mean and E{ln X} finite; the exponential law when cv = 1, the
    maximum-entropy law of a positive input of known mean alone).

    Shape k = 1/cv^2, scale theta = m cv^2 (``scipy.stats.gamma(a=k, scale=theta)``,
    ``rng.gamma(k, theta)``); std = m cv; entropy k + ln theta + ln Gamma(k) + (1 - k) psi(k)
    (scipy's, stable for large k). Gauss rule: generalised Gauss-Laguerre of the standardised
    variable z = (s - k)/sqrt(k), s = X/theta, with the closed-form Jacobi matrix
    a_j = 2j/sqrt(k), b_j = sqrt(j (j + k - 1)/k) (the monic Laguerre recurrence of
    s^(k-1) e^(-s), alpha_j = 2j + k, beta_j = j (j + k - 1)), accurate for any k
    (``roots_genlaguerre`` overflows for k > ~170).

    Parameters
    ----------
    mean : float
        > 0.
    cv : float
        Coefficient of variation std/mean, > 0.
    name : str
        The input's name, used in messages.
    """

    mean: float
    cv: float
    name: str = "x"
    kind: ClassVar[str] = "gamma"

    def __post_init__(self) -> None:
        for f in ("mean", "cv"):
            object.__setattr__(self, f, finite_real(f"{self.name}.{f}", getattr(self, f)))
        if not self.mean > 0.0:
            raise ValueError(
                f"{self.name}.mean: got {self.mean:.9g}, expected > 0 (a Gamma law is for a "
                f"positive input; state a finite support for a signed one; {_REF})"
            )
        if not self.cv > 0.0:
            raise ValueError(f"{self.name}.cv: got {self.cv:.9g}, expected > 0 ({_REF})")

    @property
    def shape(self) -> float:
        """k = 1 / cv^2."""
        return 1.0 / self.cv**2

    @property
    def scale(self) -> float:
        """theta = mean cv^2."""
        return self.mean * self.cv**2

    @property
    def std(self) -> float:
        """mean cv."""
        return self.mean * self.cv

    @property
    def support(self) -> tuple[float, float]:
        """(0, inf)."""
        return (0.0, math.inf)

    @cached_property
    def scipy(self) -> Any:
        """The frozen ``scipy.stats.gamma(a=shape, scale=scale)``."""
        from scipy import stats

        return stats.gamma(a=self.shape, scale=self.scale)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None) -> Any:
        """Draws ``rng.gamma(shape, scale, size)``; None gives a float."""
        check_rng(rng)
        return as_output(rng.gamma(self.shape, self.scale, size=size))

    def entropy(self) -> float:
        """k + ln theta + ln Gamma(k) + (1 - k) psi(k)."""
        return float(self.scipy.entropy())

    def _rule(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        z, w = gamma_gauss_standardised(self.shape, n)
        return self.mean + self.std * z, w


@dataclass(frozen=True)
class BetaLaw(ScalarLaw):
    """Beta law on ]lower, upper[ of mean m and standard deviation sigma (Soize 2017 ch. 5;
    docs/model.md section 8, seed eqs. 24-37: the maximum-entropy law of the support and the
    log-moments E{ln(X - a)}, E{ln(b - X)}, fixed through m and sigma).

    The parametrisation is the hook load's (:class:`drillopt.uq.laws.HookLoadBeta`, same
    ``alpha_beta_expressions``): x = (m - a)/(b - a), delta_X = sigma/(m - a),
    alpha = (1 - x)/delta_X^2 - x, beta = alpha (1/x - 1); X = a + (b - a) Y,
    Y ~ Beta(alpha, beta) (``scipy.stats.beta(alpha, beta, loc=a, scale=b - a)``; draws
    ``a + (b - a) rng.beta(alpha, beta)``, those of HookLoadBeta.sample). A proper Beta needs
    alpha, beta > 0, i.e. sigma < sqrt((m - a)(b - m)); the hook load further asks alpha,
    beta > 2 (:meth:`hook_load`). Entropy ln B(alpha, beta) - (alpha - 1) psi(alpha)
    - (beta - 1) psi(beta) + (alpha + beta - 2) psi(alpha + beta) + ln(b - a) (scipy's). Gauss
    rule: Gauss-Jacobi, the closed-form recurrence of :mod:`drillopt.uq.gauss_jacobi` when
    alpha + beta > 4, :func:`scipy.special.roots_jacobi` otherwise (where the closed form has
    removable 0/0 points and roots_jacobi does not overflow).

    Parameters
    ----------
    lower, upper : float
        Support, lower < upper.
    mean : float
        lower < mean < upper.
    std : float
        0 < std < sqrt((mean - lower)(upper - mean)).
    name : str
        The input's name, used in messages.
    """

    lower: float
    upper: float
    mean: float
    std: float
    name: str = "x"
    kind: ClassVar[str] = "beta"

    def __post_init__(self) -> None:
        for f in ("lower", "upper", "mean", "std"):
            object.__setattr__(self, f, finite_real(f"{self.name}.{f}", getattr(self, f)))
        a, b, m, s = self.lower, self.upper, self.mean, self.std
        _check_bounds(self.name, a, b)
        _check_mean_inside(self.name, a, b, m)
        bound = math.sqrt((m - a) * (b - m))
        if not 0.0 < s < bound:
            raise ValueError(
                f"{self.name}.std: got {s:.9g}, expected 0 < std < sqrt((mean - lower)(upper - "
                f"mean)) = {bound:.9g} for mean {m:.9g} on [{a:.9g}, {b:.9g}] (a Beta law needs "
                f"alpha, beta > 0; {_REF})"
            )

    @classmethod
    def from_hook_load(cls, law: HookLoadBeta, name: str = "hook_load") -> BetaLaw:
        """The same law as a :class:`~drillopt.uq.laws.HookLoadBeta` (w1, w2, w0, sigma)."""
        return cls(lower=law.w1, upper=law.w2, mean=law.w0, std=law.sigma, name=name)

    def hook_load(self) -> HookLoadBeta:
        """This law as a HookLoadBeta (which refuses alpha <= 2 or beta <= 2)."""
        return HookLoadBeta(w1=self.lower, w2=self.upper, w0=self.mean, sigma=self.std)

    @property
    def alpha(self) -> float:
        """alpha = (1 - x)/delta_X^2 - x."""
        return alpha_beta_expressions(self.lower, self.upper, self.mean, self.std)[0]

    @property
    def beta(self) -> float:
        """beta = alpha (1/x - 1)."""
        return alpha_beta_expressions(self.lower, self.upper, self.mean, self.std)[1]

    @property
    def support(self) -> tuple[float, float]:
        """(lower, upper)."""
        return (self.lower, self.upper)

    @cached_property
    def scipy(self) -> Any:
        """The frozen ``scipy.stats.beta(alpha, beta, loc=lower, scale=upper - lower)``."""
        from scipy import stats

        return stats.beta(self.alpha, self.beta, loc=self.lower, scale=self.upper - self.lower)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None) -> Any:
        """Draws ``lower + (upper - lower) rng.beta(alpha, beta, size)``; None gives a float."""
        check_rng(rng)
        y = rng.beta(self.alpha, self.beta, size=size)
        return as_output(self.lower + (self.upper - self.lower) * y)

    def entropy(self) -> float:
        """ln B(alpha, beta) - (alpha-1) psi(alpha) - (beta-1) psi(beta) + (alpha+beta-2)
        psi(alpha+beta) + ln(upper - lower)."""
        return float(self.scipy.entropy())

    def _rule(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        al, be = self.alpha, self.beta
        if al + be > 4.0:
            z, w = beta_gauss_standardised(al, be, n)
            return self.mean + self.std * z, w
        t, w = special.roots_jacobi(n, be - 1.0, al - 1.0)
        return self.lower + 0.5 * (self.upper - self.lower) * (1.0 + t), w / w.sum()


MaxEntLaw = UniformLaw | TruncatedExponentialLaw | GammaLaw | BetaLaw

#: ``kind`` of :meth:`to_dict` -> class (HookLoadBeta's kind included).
LAW_KINDS: dict[str, type] = {
    cls.kind: cls for cls in (UniformLaw, TruncatedExponentialLaw, GammaLaw, BetaLaw)
}
LAW_KINDS["hook_load_beta"] = HookLoadBeta


def law_from_dict(data: Mapping[str, Any]) -> MaxEntLaw | HookLoadBeta:
    """The law stored by a ``to_dict`` (any of :data:`LAW_KINDS`), by its ``kind``.

    Raises
    ------
    ValueError
        If ``kind`` is missing or unknown, or the fields are invalid.
    """
    kind = data.get("kind") if isinstance(data, Mapping) else None
    if kind not in LAW_KINDS:
        raise ValueError(f"kind: got {kind!r}, expected one of {sorted(LAW_KINDS)}")
    return LAW_KINDS[kind].from_dict(data)


def maxent_law(
    *,
    support: tuple[float, float] | None = None,
    mean: float | None = None,
    std: float | None = None,
    cv: float | None = None,
    name: str = "x",
) -> MaxEntLaw:
    """The maximum-entropy law of the information given (Jaynes 1957; Kapur 1989; Soize 2017
    ch. 5; docs/uncertainty.md).

    ======================  ========================  ==================================
    support                 also given                law
    ======================  ========================  ==================================
    (a, b) finite           nothing                   :class:`UniformLaw`
    (a, b) finite           mean                      :class:`TruncatedExponentialLaw`
    (a, b) finite           mean and std (or cv)      :class:`BetaLaw`
    (0, inf)                mean                      :class:`GammaLaw` with cv = 1
                                                      (the exponential law)
    (0, inf) or None        mean and cv (or std)      :class:`GammaLaw`
    ======================  ========================  ==================================

    With support None a std is refused (only cv, a positive input's dispersion, says the input is
    positive); cv with a finite support means std = cv mean (mean > 0).

    Parameters
    ----------
    support : (float, float), optional
        The support; ``(0, math.inf)`` states a positive input.
    mean, std, cv : float, optional
        Mean, standard deviation, coefficient of variation (at most one of std and cv).
    name : str
        The input's name; messages read ``"<name>.<field>: got <value>, expected <what>"``.

    Returns
    -------
    UniformLaw, TruncatedExponentialLaw, GammaLaw or BetaLaw

    Raises
    ------
    ValueError
        On inconsistent or insufficient information: a support with lower >= upper or other
        than finite or (0, inf), a mean outside the support, std too large for a Beta (the bound
        is given), cv <= 0, a non-positive mean for a Gamma, std and cv both, a dispersion
        without a mean.
    """
    if std is not None and cv is not None:
        raise ValueError(
            f"{name}.cv: got std = {std!r} and cv = {cv!r}, expected only one of std and cv"
        )
    if (std is not None or cv is not None) and mean is None:
        which = "std" if std is not None else "cv"
        raise ValueError(f"{name}.mean: got None with {which}, expected the mean too ({_REF})")
    if mean is not None:
        mean = finite_real(f"{name}.mean", mean)
    if std is not None:
        std = finite_real(f"{name}.std", std)
        if not std > 0.0:
            raise ValueError(f"{name}.std: got {std:.9g}, expected > 0 ({_REF})")
    if cv is not None:
        cv = finite_real(f"{name}.cv", cv)
        if not cv > 0.0:
            raise ValueError(f"{name}.cv: got {cv:.9g}, expected > 0 ({_REF})")
    if support is None:
        if mean is None:
            raise ValueError(f"{name}.support: got None, expected (lower, upper) ({_REF})")
        if cv is None:
            raise ValueError(
                f"{name}.support: got None with mean {'and std ' if std is not None else ''}"
                f"only, expected a finite support (lower, upper), or (0, inf) or a cv for a "
                f"positive input ({_REF})"
            )
        return GammaLaw(mean=mean, cv=cv, name=name)
    try:
        lo, hi = (float(v) for v in support)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name}.support: got {support!r}, expected two numbers (lower, upper)"
        ) from None
    if lo == 0.0 and hi == math.inf:
        if mean is None:
            raise ValueError(
                f"{name}.mean: got None for the support (0, inf), expected a mean > 0 ({_REF})"
            )
        if std is not None and mean > 0.0:
            cv = std / mean
        return GammaLaw(mean=mean, cv=1.0 if cv is None else cv, name=name)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(
            f"{name}.support: got ({lo:.9g}, {hi:.9g}), expected finite bounds or (0, inf) ({_REF})"
        )
    _check_bounds(name, lo, hi)
    if mean is None:
        return UniformLaw(lower=lo, upper=hi, name=name)
    if std is None and cv is None:
        return TruncatedExponentialLaw(lower=lo, upper=hi, mean=mean, name=name)
    if cv is not None:
        if not mean > 0.0:
            raise ValueError(
                f"{name}.mean: got {mean:.9g} with cv, expected > 0 (cv = std/mean is for a "
                f"positive mean; give std instead)"
            )
        std = cv * mean
    return BetaLaw(lower=lo, upper=hi, mean=mean, std=std, name=name)
