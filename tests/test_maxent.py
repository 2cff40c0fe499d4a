"""Tests of the maximum-entropy laws of drillopt.uq.maxent (docs/uncertainty.md)."""

from __future__ import annotations

import json
import math
import re
import warnings
from fractions import Fraction

import numpy as np
import pytest
from scipy import integrate, special, stats
from scipy.optimize import brentq, fsolve

from drillopt.uq import maxent_rules
from drillopt.uq.laws import HookLoadBeta
from drillopt.uq.maxent import (
    LAW_KINDS,
    BetaLaw,
    GammaLaw,
    TruncatedExponentialLaw,
    UniformLaw,
    law_from_dict,
    maxent_law,
    truncexp_rate,
)

W1, W2, W0 = 408e3, 1078e3, 978e3  # the seed's hook-load support and mean (N)

LAWS = {
    "uniform": UniformLaw(1.0, 3.0),
    "truncexp_small_mu": TruncatedExponentialLaw(1.0, 3.0, 2.15),  # |mu| < 1
    "truncexp_mu_4": TruncatedExponentialLaw(-2.0, 5.0, 3.6),
    "truncexp_mu_500_low": TruncatedExponentialLaw(1.0, 3.0, 1.002),
    "truncexp_mu_1e5_high": TruncatedExponentialLaw(0.0, 1.0, 1.0 - 5e-6),
    "gamma": GammaLaw(2.0, 0.3),
    "exponential": GammaLaw(2.0, 1.0),
    "gamma_large_shape": GammaLaw(5.0, 0.01),
    "beta": BetaLaw(1.0, 3.0, 2.5, 0.2),
    "beta_hook_load": BetaLaw(W1, W2, W0, 5e3),
}
#: densities unbounded at an end (shape < 1): kept out of the tests that integrate the pdf
SINGULAR = {
    "gamma_small_shape": GammaLaw(1.0, 2.0),  # k = 1/4
    "beta_small_shapes": BetaLaw(1.0, 3.0, 2.2, 0.55),  # beta = 0.87, alpha + beta < 4
}
IDS = list(LAWS)
ALL = {**LAWS, **SINGULAR}


#: the densities and cdfs met by the quadratures, per law, method and point (:func:`memo_pdf`)
_MEMO: dict[tuple[int, str], tuple[object, dict[float, float]]] = {}


def _remembered(law, method: str, x):
    """``getattr(law, method)(x)``, remembered for a float x (:func:`memo_pdf`)."""
    key = (id(law), method)
    entry = _MEMO.get(key)
    if entry is None:  # the law is kept with its table, so that its id is not reused
        entry = _MEMO[key] = (law, {})
    table = entry[1]
    if type(x) is not float or x == 0.0:  # 0.0 and -0.0 are one key
        return getattr(law, method)(x)
    if x not in table:
        table[x] = getattr(law, method)(x)
    return table[x]


def memo_pdf(law, x):
    """``law.pdf(x)``, remembered for a float x: the quadratures of this module evaluate the
    same laws at the same points (the same subintervals, the same Gauss-Kronrod nodes) again and
    again; the value is the one law.pdf gives, bit for bit."""
    return _remembered(law, "pdf", x)


def memo_cdf(law, x):
    """``law.cdf(x)``, remembered as :func:`memo_pdf`."""
    return _remembered(law, "cdf", x)


def expect(law, f, extra=()):
    """E{f(X)} by adaptive quadrature of f pdf, split at quantiles (independent of the rules)."""
    lo, hi = law.support
    tails = 10.0 ** -np.arange(3, 16, 3)
    cuts = law.quantile(np.concatenate([tails, [0.05, 0.3, 0.5, 0.7, 0.95], 1 - tails]))
    edges = sorted({lo, *cuts.tolist(), *extra, hi})
    total = 0.0
    with warnings.catch_warnings():
        # asking for 1.5e-14 makes QUADPACK warn next to an end where x rounds (the 1e5 rate);
        # the assertions' tolerances, not the warning, decide
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            if b > a:
                val = integrate.quad(
                    lambda x: f(x) * memo_pdf(law, x), a, b, epsabs=0.0, epsrel=1.5e-14, limit=400
                )[0]
                total += val
    return total


def std_moment(law, k):
    """E{z^k} and E{|z|^k}, z = (X - mean)/std, by quadrature."""
    m, s = law.mean, law.std
    return (
        expect(law, lambda x: ((x - m) / s) ** k, extra=(m,)),
        expect(law, lambda x: abs((x - m) / s) ** k, extra=(m,)),
    )


# ---------------------------------------------------------------------- moments and sampling


@pytest.mark.parametrize("key", list(ALL))
def test_sample_mean_and_std_within_four_standard_errors(key):
    law = ALL[key]
    n = 40_000
    x = law.sample(np.random.default_rng(20261221), n)
    nodes, w = law.gauss(4)
    mu4 = float(w @ ((nodes - law.mean) ** 4))  # exact (degree 4 <= 7)
    assert abs(x.mean() - law.mean) < 4 * law.std / math.sqrt(n)
    assert abs(x.var() - law.variance) < 4 * math.sqrt((mu4 - law.variance**2) / n)
    lo, hi = law.support
    assert np.all((x >= lo) & (x <= hi))


@pytest.mark.parametrize("key", IDS)
def test_pdf_integrates_to_one_and_has_the_stated_mean_and_std(key):
    law = LAWS[key]
    assert expect(law, lambda x: 1.0) == pytest.approx(1.0, abs=1e-11)
    assert expect(law, lambda x: x - law.mean) == pytest.approx(0.0, abs=1e-11 * law.std)
    assert std_moment(law, 2)[0] == pytest.approx(1.0, rel=1e-10)


@pytest.mark.parametrize("key", IDS)
def test_cdf_and_quantile_are_inverses_and_cdf_integrates_the_pdf(key):
    law = LAWS[key]
    p = np.array([1e-9, 1e-4, 0.02, 0.25, 0.5, 0.75, 0.98, 1 - 1e-4])
    x = law.quantile(p)
    assert np.all(np.diff(x) > 0)
    np.testing.assert_allclose(law.cdf(x), p, rtol=1e-9, atol=1e-13)
    np.testing.assert_allclose(law.quantile(law.cdf(x)), x, rtol=1e-12, atol=1e-9 * law.std)
    start = law.quantile(1e-9)
    for xi, pi in zip(x[2:7], p[2:7], strict=True):
        got = 1e-9 + integrate.quad(law.pdf, start, xi, epsabs=0, epsrel=1e-13, limit=200)[0]
        assert got == pytest.approx(pi, rel=1e-8)
    assert law.ppf(0.3) == law.quantile(0.3)
    with pytest.raises(ValueError, match=r"x\.p: got"):
        law.quantile(1.5)


def test_pdf_outside_the_support_is_zero():
    for law in LAWS.values():
        lo, hi = law.support
        below = lo - 1.0
        above = hi + 1.0 if math.isfinite(hi) else None
        assert law.pdf(below) == 0.0 and law.cdf(below) == 0.0
        if above is not None:
            assert law.pdf(above) == 0.0 and law.cdf(above) == 1.0


# ---------------------------------------------------------------------- Gauss rules


@pytest.mark.parametrize("key", list(ALL))
@pytest.mark.parametrize("n", [1, 3, 8])
def test_gauss_rule_is_exact_to_degree_2n_minus_1(key, n):
    law = ALL[key]
    nodes, w = law.gauss(n)
    lo, hi = law.support
    assert nodes.shape == w.shape == (n,)
    assert np.all(w > 0) and w.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.all((nodes > lo) & (nodes < hi)) and np.all(np.diff(nodes) > 0)
    z = (nodes - law.mean) / law.std
    # rounding of x itself moves z by up to dz (5e-6 std next to x = 1: 2e-11)
    dz = 4 * np.finfo(float).eps * max(abs(lo), abs(nodes[-1])) / law.std
    previous = 1.0
    for k in range(2 * n + 1):
        exact, absolute = reference_moment(law, k)
        if k < 2 * n:
            tol = 1e-12 * absolute + 1e-14 + k * previous * dz
            assert abs(w @ z**k - exact) <= tol, (k, w @ z**k, exact)
        elif n > 1:  # and not beyond: degree 2n is not integrated exactly
            assert abs(w @ z**k - exact) > 1e-6 * absolute
        previous = absolute


def _standardised(raw: list[Fraction], jmax: int) -> list[float]:
    """E{((Y - E Y)/std Y)^j}, j <= jmax, from the exact raw moments E{Y^i}."""
    mean = raw[1]
    central = [
        sum(math.comb(j, i) * raw[i] * (-mean) ** (j - i) for i in range(j + 1))
        for j in range(jmax + 1)
    ]
    std = math.sqrt(central[2])
    return [float(c) / std**j for j, c in enumerate(central)]


def reference_moment(law, k):
    """E{z^k} and E{|z|^k} (z standardised): exact for the uniform, Gamma and Beta laws (raw
    moments in rational arithmetic), by quadrature for the truncated exponential."""
    if isinstance(law, TruncatedExponentialLaw):
        return std_moment(law, k)
    if isinstance(law, UniformLaw):
        e = 0.0 if k % 2 else 3 ** (k / 2) / (k + 1)  # z = sqrt(3) t, t uniform on [-1, 1]
        return e, 3 ** (k / 2) / (k + 1)
    raw = [Fraction(1)]
    if isinstance(law, GammaLaw):
        a = Fraction(law.shape)
        for i in range(max(k + 1, 2)):
            raw.append(raw[-1] * (a + i))
    else:
        a, b = Fraction(law.alpha), Fraction(law.beta)
        for i in range(max(k + 1, 2)):
            raw.append(raw[-1] * (a + i) / (a + b + i))
    m = _standardised(raw, max(k + 1, 2))
    # E|z|^k for even k, the bound (E z^(k-1) + E z^(k+1))/2 >= E|z|^k for odd k
    return m[k], m[k] if k % 2 == 0 else 0.5 * (m[k - 1] + m[k + 1])


def _gamma_std_moments(k: float, jmax: int) -> list[float]:
    """Exact E{((S - k)/sqrt k)^j}, S ~ Gamma(k, 1), from the rising factorials."""
    kk = Fraction(k)
    raw = [Fraction(1)]
    for i in range(jmax):
        raw.append(raw[-1] * (kk + i))
    out = []
    for j in range(jmax + 1):
        c = sum(math.comb(j, i) * raw[i] * (-kk) ** (j - i) for i in range(j + 1))
        out.append(float(c) / k ** (j / 2))
    return out


@pytest.mark.parametrize("cv", [2.0, 0.3, 0.01, 1e-3])
def test_gamma_rule_against_exact_moments_for_any_shape(cv):
    law = GammaLaw(3.0, cv)
    n = 10
    nodes, w = law.gauss(n)
    z = (nodes - law.mean) / law.std
    exact = _gamma_std_moments(law.shape, 2 * n)
    for k, e in enumerate(exact[:-1]):
        scale = abs(e) if k % 2 == 0 else 0.5 * (exact[k - 1] + exact[k + 1])  # >= E|z|^k
        assert abs(w @ z**k - e) <= 1e-12 * scale + 1e-15, (k, w @ z**k, e)


@pytest.mark.parametrize("n", [30, 60])
def test_long_tailed_rules_stay_exact_for_many_nodes(n):
    # the exponential law (moments k!): the Gamma with cv = 1 and the truncated exponential of
    # rate -1 on [0, 1000] (whose cut tail is e^-1000); eigenvector weights, instead of the
    # Christoffel numbers, put E{X^59} off by 2e-4 at n = 30
    for law in (
        GammaLaw(1.0, 1.0),
        TruncatedExponentialLaw(0.0, 1000.0, 1.0),
    ):
        nodes, w = law.gauss(n)
        for k in range(2 * n):
            assert w @ nodes**k / math.factorial(k) == pytest.approx(1.0, rel=1e-12), (law, k)
    t, lw = special.roots_laguerre(n)
    np.testing.assert_allclose(GammaLaw(1.0, 1.0).gauss(n)[0], t, rtol=1e-12)


def test_uniform_rule_is_gauss_legendre():
    t, w = special.roots_legendre(6)
    nodes, weights = UniformLaw(-1.0, 1.0).gauss(6)
    np.testing.assert_allclose(nodes, t, atol=1e-15)
    np.testing.assert_allclose(weights, w / 2, rtol=1e-13)


def test_discrete_gauss_reproduces_a_known_rule():
    # Stieltjes/Lanczos on the 40-point Legendre measure gives the 7-point Legendre rule
    t, w = special.roots_legendre(40)
    nodes, weights = maxent_rules.discrete_gauss(t, w / w.sum(), 7)
    t7, w7 = special.roots_legendre(7)
    np.testing.assert_allclose(nodes, t7, atol=1e-14)
    np.testing.assert_allclose(weights, w7 / 2, rtol=1e-12)


def test_gauss_refuses_bad_n_and_expectation_uses_the_rule():
    law = LAWS["truncexp_mu_4"]
    for bad in (0, 2.0, True, -1):
        with pytest.raises(ValueError, match="n: got"):
            law.gauss(bad)
    assert law.expectation(lambda x: x**3, n=2) == pytest.approx(expect(law, lambda x: x**3))
    assert law.expectation(lambda x: np.stack([x, x**2], axis=1), n=3).shape == (2,)


# ---------------------------------------------------------------------- the truncated exponential


@pytest.mark.parametrize(
    "mean", [1.0 + 1e-9, 1.001, 1.5, 1.99, 2.0 - 1e-9, 2.0 + 1e-7, 2.7, 3.0 - 1e-7]
)
def test_truncexp_mean_is_the_stated_mean(mean):
    law = TruncatedExponentialLaw(1.0, 3.0, mean)
    assert maxent_rules.truncexp_mean(1.0, 3.0, law.rate) == pytest.approx(mean, rel=1e-12)
    # quadrature in x, limited by the rounding of x next to an end (width 1e-9 at x = 1)
    assert expect(law, lambda x: (x - mean) / law.std) == pytest.approx(0.0, abs=1e-6)
    assert law.gauss(1)[0][0] == pytest.approx(mean, rel=1e-12)
    assert (law.rate > 0) == (mean > 2.0)


def test_truncexp_hand_value():
    # on [0, 1] with rate 2: mean = 1/(1 - e^-2) - 1/2
    law = TruncatedExponentialLaw(0.0, 1.0, 1.0 / (1.0 - math.exp(-2.0)) - 0.5)
    assert law.rate == pytest.approx(2.0, rel=1e-13)
    x = np.linspace(0, 1, 7)
    np.testing.assert_allclose(law.pdf(x), 2 * np.exp(2 * x) / (math.exp(2) - 1), rtol=1e-13)
    np.testing.assert_allclose(law.cdf(x), np.expm1(2 * x) / math.expm1(2), rtol=1e-13)


@pytest.mark.parametrize("mean", [1.3, 1.01])
def test_truncexp_agrees_with_scipy_truncexpon_in_the_decaying_case(mean):
    law = TruncatedExponentialLaw(1.0, 3.0, mean)
    s = -1.0 / law.rate  # X = 1 + Y, Y ~ truncexpon(b = 2/s, scale = s)
    ref = stats.truncexpon(b=2.0 / s, loc=1.0, scale=s)
    x = law.quantile(np.linspace(0.01, 0.99, 9))
    np.testing.assert_allclose(law.pdf(x), ref.pdf(x), rtol=1e-10)
    np.testing.assert_allclose(law.cdf(x), ref.cdf(x), rtol=1e-10)
    assert law.std == pytest.approx(ref.std(), rel=1e-9)
    assert ref.mean() == pytest.approx(mean, rel=1e-12)
    assert law.entropy() == pytest.approx(ref.entropy(), rel=1e-9)


def test_truncexp_tends_to_the_uniform_as_lambda_tends_to_zero():
    uni = UniformLaw(1.0, 3.0)
    exact = TruncatedExponentialLaw(1.0, 3.0, 2.0)
    assert exact.rate == 0.0
    x = np.linspace(1.0, 3.0, 11)
    p = np.linspace(0.0, 1.0, 11)
    previous = math.inf
    for eps in (1e-2, 1e-4, 1e-6, 1e-9, 1e-12):
        law = TruncatedExponentialLaw(1.0, 3.0, 2.0 + eps)
        assert law.rate == pytest.approx(3.0 * eps, rel=1e-3)  # L(mu) ~ mu/3, h = 1
        err = max(
            np.max(np.abs(law.pdf(x) - uni.pdf(x))),
            np.max(np.abs(law.cdf(x) - uni.cdf(x))),
            np.max(np.abs(law.quantile(p) - uni.quantile(p))),
            abs(law.std - uni.std),
            abs(law.entropy() - uni.entropy()),
            np.max(np.abs(law.gauss(5)[0] - uni.gauss(5)[0])),
        )
        assert err < 10 * eps and err < previous
        previous = err
    for f in ("pdf", "cdf"):
        np.testing.assert_allclose(getattr(exact, f)(x), getattr(uni, f)(x), rtol=1e-15)
    np.testing.assert_allclose(exact.gauss(6)[0], uni.gauss(6)[0], atol=1e-14)
    assert exact.entropy() == uni.entropy()


def test_truncexp_extreme_rates_are_finite_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for mean in (1e-12, 1.0 - 1e-12):
            law = TruncatedExponentialLaw(0.0, 1.0, mean)
            assert abs(law.rate) > 1e11
            assert math.isfinite(law.entropy()) and law.std == pytest.approx(1e-12, rel=1e-6)
            q = law.quantile(np.linspace(0, 1, 5))
            assert np.all(np.isfinite(law.pdf(q))) and np.all(np.diff(law.cdf(q)) >= 0)
            nodes, w = law.gauss(5)
            assert np.all(np.isfinite(nodes)) and w @ nodes == pytest.approx(mean, rel=1e-12)


def test_langevin_series_and_closed_form_meet():
    for mu in (0.0999999, 0.1000001):
        closed = 1 / math.tanh(mu) - 1 / mu
        assert maxent_rules.langevin(mu) == pytest.approx(closed, rel=1e-13)
        var = 1 / mu**2 - 1 / math.sinh(mu) ** 2
        assert maxent_rules.langevin_variance(mu) == pytest.approx(var, rel=1e-12)
        assert maxent_rules.langevin(-mu) == -maxent_rules.langevin(mu)


# ---------------------------------------------------------------------- entropy


@pytest.mark.parametrize("key", IDS)
def test_entropy_is_minus_the_mean_log_density(key):
    law = LAWS[key]
    h = -expect(law, lambda x: _log_pdf(law, x))
    assert law.entropy() == pytest.approx(h, rel=1e-9, abs=1e-10)


def test_entropy_closed_forms():
    assert UniformLaw(2.0, 7.0).entropy() == pytest.approx(math.log(5.0), rel=1e-15)
    g = GammaLaw(3.0, 0.5)
    k, th = g.shape, g.scale
    assert (k, th) == (4.0, 0.75)
    closed = k + math.log(th) + math.lgamma(k) + (1 - k) * special.digamma(k)
    assert g.entropy() == pytest.approx(closed, rel=1e-14)
    b = LAWS["beta"]
    a_, b_ = b.alpha, b.beta
    closed = (
        special.betaln(a_, b_)
        - (a_ - 1) * special.digamma(a_)
        - (b_ - 1) * special.digamma(b_)
        + (a_ + b_ - 2) * special.digamma(a_ + b_)
        + math.log(2.0)
    )
    assert b.entropy() == pytest.approx(closed, rel=1e-13)


# ---------------------------------------------------------------------- maximum entropy


def _constraints(law):
    """The functions whose expectations define the law's maximum-entropy problem."""
    if isinstance(law, UniformLaw):
        return [lambda x: 1.0]
    if isinstance(law, TruncatedExponentialLaw):
        return [lambda x: 1.0, lambda x: x]
    if isinstance(law, GammaLaw):
        return [lambda x: 1.0, lambda x: x, math.log]
    return [lambda x: 1.0, lambda x: math.log(x - law.lower), lambda x: math.log(law.upper - x)]


def _log_pdf(law, x):
    """ln p(x), 0 where p underflows to 0 (p ln p -> 0 there)."""
    p = memo_pdf(law, x)
    return math.log(p) if p > 0 else 0.0


def _entropy_changes(law, constraints, eps=0.05):
    """Entropy change of p (1 + eps h) for bounded h with E{h c} = 0 for every constraint c.

    h is the combination of the bounded P_j(2 F(x) - 1), j = 1..m (Legendre polynomials of the
    cdf, m = number of constraints + 1) orthogonal to the constraints;
    H(p(1 + eps h)) - H(p) = -eps E{h ln p} - E{(1 + eps h) ln(1 + eps h)}.
    """
    m = len(constraints) + 1

    def leg(j):
        return lambda x: special.eval_legendre(j, 2 * memo_cdf(law, x) - 1)

    def prod(f, g):
        return lambda x: f(x) * g(x)

    basis = [leg(j) for j in range(1, m + 1)]
    gram = np.array([[expect(law, prod(c, b)) for b in basis] for c in constraints])
    null = np.linalg.svd(gram)[2][len(constraints) :]
    changes = []
    for coef in null:

        def h(x, coef=coef):
            return sum(cj * b(x) for cj, b in zip(coef, basis, strict=True))

        assert max(abs(expect(law, prod(c, h))) for c in constraints) < 1e-9
        first = expect(law, lambda x, h=h: h(x) * _log_pdf(law, x))
        for e in (eps, -eps):
            second = expect(law, lambda x, e=e, h=h: (1 + e * h(x)) * math.log1p(e * h(x)))
            changes.append(-e * first - second)
    return changes


@pytest.mark.parametrize(
    "key", ["uniform", "truncexp_small_mu", "truncexp_mu_4", "gamma", "exponential", "beta"]
)
def test_no_perturbed_law_with_the_same_constraints_has_more_entropy(key):
    law = LAWS[key]
    changes = _entropy_changes(law, _constraints(law))
    assert max(changes) < 0.0, changes


def test_the_perturbation_test_can_fail_beta_is_not_maxent_for_mean_and_variance_alone():
    law = LAWS["beta"]
    changes = _entropy_changes(law, [lambda x: 1.0, lambda x: x, lambda x: x * x])
    assert max(changes) > 1e-4, changes


def test_uniform_beats_any_law_on_its_support():
    uni = UniformLaw(1.0, 3.0)
    others = [BetaLaw(1.0, 3.0, m, s) for m in (1.5, 2.0, 2.7) for s in (0.1, 0.4, 0.55)]
    others += [TruncatedExponentialLaw(1.0, 3.0, m) for m in (1.2, 2.01, 2.9)]
    assert all(o.entropy() < uni.entropy() for o in others)


def _truncnorm(a, b, mean, scale):
    """The truncated normal on [a, b] of this mean and normal scale."""

    def gap(loc):
        return stats.truncnorm((a - loc) / scale, (b - loc) / scale, loc, scale).mean() - mean

    loc = brentq(gap, a - 20 * (b - a), b + 20 * (b - a), xtol=1e-14)
    return stats.truncnorm((a - loc) / scale, (b - loc) / scale, loc, scale)


def test_truncated_exponential_beats_other_laws_of_the_same_support_and_mean():
    law = TruncatedExponentialLaw(1.0, 3.0, 2.4)
    rivals = [BetaLaw(1.0, 3.0, 2.4, s).entropy() for s in (0.2, 0.45, 0.6, 0.75)]
    rivals += [_truncnorm(1.0, 3.0, 2.4, s).entropy() for s in (0.3, 0.8, 2.0, 5.0)]
    assert max(rivals) < law.entropy()


def test_gamma_beats_lognormal_and_weibull_of_the_same_mean_and_log_mean():
    law = GammaLaw(2.0, 0.4)
    log_mean = special.digamma(law.shape) + math.log(law.scale)  # E{ln X}
    s2 = 2 * (math.log(law.mean) - log_mean)  # lognormal: E X = e^(mu + s^2/2), E ln X = mu
    lognormal = stats.lognorm(math.sqrt(s2), scale=math.exp(log_mean))
    assert lognormal.mean() == pytest.approx(law.mean, rel=1e-12)

    def weibull(k):  # E ln X = ln lam - gamma/k, E X = lam Gamma(1 + 1/k)
        lam = math.exp(log_mean + np.euler_gamma / k)
        return stats.weibull_min(k, scale=lam)

    k = brentq(lambda k: weibull(k).mean() - law.mean, 0.5, 50)
    assert expect(law, math.log) == pytest.approx(log_mean, rel=1e-12)
    assert lognormal.entropy() < law.entropy() and weibull(k).entropy() < law.entropy()


def test_beta_beats_truncated_normal_of_same_log_moments_not_of_same_std():
    law = LAWS["beta"]
    target = [expect(law, c) for c in _constraints(law)[1:]]

    def log_moments(params):
        loc, log_scale = params
        sc = math.exp(log_scale)
        tn = stats.truncnorm((1.0 - loc) / sc, (3.0 - loc) / sc, loc, sc)
        pairs = zip(_constraints(law)[1:], target, strict=True)
        return [tn.expect(c, lb=1.0, ub=3.0) - t for c, t in pairs]

    loc, log_scale = fsolve(log_moments, [law.mean, math.log(law.std)], xtol=1e-12)
    assert max(abs(v) for v in log_moments([loc, log_scale])) < 1e-8
    sc = math.exp(log_scale)
    same_logs = stats.truncnorm((1.0 - loc) / sc, (3.0 - loc) / sc, loc, sc)
    assert same_logs.entropy() < law.entropy()
    # with only support, mean and std as information the truncated normal would be chosen
    scale = brentq(lambda s: _truncnorm(1.0, 3.0, law.mean, s).std() - law.std, 0.05, 3.0)
    matched = _truncnorm(1.0, 3.0, law.mean, scale)
    assert matched.std() == pytest.approx(law.std, rel=1e-8)
    assert matched.entropy() > law.entropy()


# ---------------------------------------------------------------------- the Beta and the hook load


def test_beta_law_is_the_hook_load_law():
    hook = HookLoadBeta(w1=W1, w2=W2, w0=W0, sigma=5e3)
    law = BetaLaw.from_hook_load(hook)
    assert (law.alpha, law.beta) == (hook.alpha, hook.beta)
    x = hook.quantile(np.array([0.1, 0.5, 0.9]))
    np.testing.assert_allclose(law.pdf(x), hook.pdf(x), rtol=1e-13)
    a = law.sample(np.random.default_rng(7), 5)
    b = hook.sample(np.random.default_rng(7), 5)
    np.testing.assert_array_equal(a, b)
    for got, ref in zip(law.gauss(6), hook.gauss_nodes(6), strict=True):
        np.testing.assert_array_equal(got, ref)
    assert law.hook_load() == hook
    assert maxent_law(support=(W1, W2), mean=W0, std=5e3, name="hook_load") == law


def test_hook_load_refuses_what_a_proper_beta_accepts():
    law = BetaLaw(W1, W2, W0, 150e3)  # alpha, beta > 0 but beta < 2
    assert 0 < law.beta < 2
    with pytest.raises(ValueError, match="sigma: got"):
        law.hook_load()


# ---------------------------------------------------------------------- seeds, storage, choice


@pytest.mark.parametrize("key", list(ALL))
def test_same_seed_same_samples(key):
    law = ALL[key]
    a = law.sample(np.random.default_rng(123), 6)
    np.testing.assert_array_equal(a, law.sample(np.random.default_rng(123), 6))
    assert not np.array_equal(a, law.sample(np.random.default_rng(124), 6))
    assert isinstance(law.sample(np.random.default_rng(1)), float)
    assert law.sample(np.random.default_rng(1), (2, 3)).shape == (2, 3)
    with pytest.raises(TypeError, match="rng: got int"):
        law.sample(123)


@pytest.mark.parametrize("key", list(ALL))
def test_json_round_trip(key):
    law = ALL[key]
    data = json.loads(json.dumps(law.to_dict()))
    assert data["kind"] in LAW_KINDS
    back = law_from_dict(data)
    assert back == law and type(back) is type(law)
    assert type(law).from_dict(data) == law


def test_from_dict_errors_and_hook_load_kind():
    hook = HookLoadBeta(w1=W1, w2=W2, w0=W0, sigma=5e3)
    assert law_from_dict(hook.to_dict()) == hook
    with pytest.raises(ValueError, match="kind: got 'normal'"):
        law_from_dict({"kind": "normal", "mean": 1.0})
    with pytest.raises(ValueError, match=r"keys: got missing \['cv'\], unknown \['std'\]"):
        law_from_dict({"kind": "gamma", "mean": 1.0, "std": 0.1})
    with pytest.raises(ValueError, match="kind: got 'gamma', expected 'uniform'"):
        UniformLaw.from_dict({"kind": "gamma", "mean": 1.0, "cv": 0.1})


@pytest.mark.parametrize(
    "kwargs, cls",
    [
        ({"support": (1, 3)}, UniformLaw),
        ({"support": (1, 3), "mean": 2.5}, TruncatedExponentialLaw),
        ({"support": (1, 3), "mean": 2.5, "std": 0.2}, BetaLaw),
        ({"support": (1, 3), "mean": 2.5, "cv": 0.08}, BetaLaw),
        ({"mean": 2.0, "cv": 0.3}, GammaLaw),
        ({"support": (0, math.inf), "mean": 2.0, "cv": 0.3}, GammaLaw),
        ({"support": (0, math.inf), "mean": 2.0, "std": 0.6}, GammaLaw),
        ({"support": (0, math.inf), "mean": 2.0}, GammaLaw),
    ],
)
def test_maxent_law_picks_the_law_from_the_information(kwargs, cls):
    law = maxent_law(name="friction", **kwargs)
    assert type(law) is cls and law.name == "friction"
    if "mean" in kwargs:
        assert law.mean == pytest.approx(kwargs["mean"], rel=1e-12)
    if "std" in kwargs or "cv" in kwargs:
        std = kwargs.get("std") or kwargs["cv"] * kwargs["mean"]
        assert law.std == pytest.approx(std, rel=1e-12)
    if cls is GammaLaw and "cv" not in kwargs and "std" not in kwargs:
        assert law.cv == 1.0  # the exponential law


@pytest.mark.parametrize(
    "kwargs, pattern",
    [
        ({"support": (3, 1)}, r"f\.support: got \[3, 1\], expected lower < upper"),
        ({"support": (1, 1), "mean": 1}, r"f\.support: got \[1, 1\]"),
        ({"support": (1, 3), "mean": 3.5}, r"f\.mean: got 3\.5, expected lower < mean < upper"),
        ({"support": (1, 3), "mean": 1.0}, r"f\.mean: got 1, expected lower < mean"),
        (
            {"support": (1, 3), "mean": 2.5, "std": 0.9},
            r"f\.std: got 0\.9, expected 0 < std < sqrt\(\(mean - lower\)\(upper - mean\)\) = "
            r"0\.866025404",
        ),
        ({"support": (1, 3), "mean": 2.5, "std": -0.1}, r"f\.std: got -0\.1, expected > 0"),
        ({"mean": 2.0, "cv": 0.0}, r"f\.cv: got 0, expected > 0"),
        ({"mean": 2.0, "cv": -1.0}, r"f\.cv: got -1, expected > 0"),
        ({"mean": -2.0, "cv": 0.1}, r"f\.mean: got -2, expected > 0 \(a Gamma law is for a po"),
        ({"support": (0, math.inf), "mean": -2.0, "std": 1}, r"f\.mean: got -2, expected > 0"),
        ({"support": (0, math.inf)}, r"f\.mean: got None for the support \(0, inf\)"),
        ({"support": (1, 3), "std": 0.1}, r"f\.mean: got None with std, expected the mean"),
        ({"mean": 1.0, "std": 0.1, "cv": 0.1}, r"f\.cv: got std = 0\.1 and cv = 0\.1"),
        ({"mean": 1.0}, r"f\.support: got None with mean only"),
        ({"mean": 1.0, "std": 0.1}, r"f\.support: got None with mean and std only"),
        ({}, r"f\.support: got None, expected \(lower, upper\)"),
        ({"support": (1, math.inf), "mean": 2}, r"f\.support: got \(1, inf\), expected finite"),
        ({"support": "ab"}, r"f\.support: got 'ab', expected two numbers"),
        ({"support": (1, 3), "mean": math.nan}, r"f\.mean: got nan, expected a finite real"),
        ({"support": (1, 3), "mean": -1.0, "cv": 0.1}, r"f\.mean: got -1 with cv, expected > 0"),
    ],
)
def test_maxent_law_refuses_inconsistent_information_naming_the_field(kwargs, pattern):
    with pytest.raises(ValueError, match=pattern):
        maxent_law(name="f", **kwargs)


def test_constructors_validate_too():
    with pytest.raises(ValueError, match=re.escape("x.upper: got '3'")):
        UniformLaw(1.0, "3")
    with pytest.raises(ValueError, match=r"x\.mean: got 0\.5, expected lower < mean"):
        truncexp_rate(1.0, 3.0, 0.5)
    with pytest.raises(ValueError, match=r"x\.mean: got 0, expected > 0"):
        GammaLaw(0.0, 0.5)
