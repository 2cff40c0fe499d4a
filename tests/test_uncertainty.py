"""Tests of the Beta model of the weight-on-hook (docs/model.md section 8, seed eqs. 24-37)."""

from __future__ import annotations

import json
import math
import re
from fractions import Fraction

import numpy as np
import pytest
from scipy import integrate, stats
from scipy.optimize import brentq

from drillopt.io.casefile import load_case
from drillopt.uq.laws import HookLoadBeta, beta_parameters, max_sigma, realisation_rng

W1, W2, W0 = 408e3, 1078e3, 978e3  # the seed's support and mean hook load (N)
SPAN = W2 - W1
SEED_MAX_SIGMA = 25e3 / 3.0 * math.sqrt(57.0)  # (25/3) sqrt(57) kN: x = 57/67, beta bound
EPS = np.finfo(float).eps


def seed_law(sigma: float) -> HookLoadBeta:
    return HookLoadBeta(w1=W1, w2=W2, w0=W0, sigma=sigma)


def spec_alpha_beta(w1: float, w2: float, w0: float, sigma: float) -> tuple[float, float]:
    """alpha, beta written as in docs/model.md section 8 (independent of the module's
    arrangement)."""
    x = (w0 - w1) / (w2 - w1)
    delta = sigma / w0
    delta_x = delta * w0 / (w0 - w1)
    alpha = (1 - x) / delta_x**2 - x
    return alpha, alpha * (1 / x - 1)


def _central_moments_fraction(alpha: float, beta: float, kmax: int) -> tuple[list, Fraction]:
    """Exact central moments E{(X - E X)^k}, k = 0..kmax, and Var X of Beta(alpha, beta)."""
    a, b = Fraction(alpha), Fraction(beta)
    raw = [Fraction(1)]
    for i in range(kmax):
        raw.append(raw[-1] * (a + i) / (a + b + i))
    mu = a / (a + b)
    central = [
        sum(math.comb(k, j) * raw[j] * (-mu) ** (k - j) for j in range(k + 1))
        for k in range(kmax + 1)
    ]
    return central, a * b / ((a + b) ** 2 * (a + b + 1))


def _det(m: list[list[Fraction]]) -> Fraction:
    """Determinant by exact Gaussian elimination."""
    m = [row[:] for row in m]
    det = Fraction(1)
    for i in range(len(m)):
        piv = next(r for r in range(i, len(m)) if m[r][i] != 0)
        if piv != i:
            m[i], m[piv] = m[piv], m[i]
            det = -det
        det *= m[i][i]
        for r in range(i + 1, len(m)):
            f = m[r][i] / m[i][i]
            m[r] = [u - f * v for u, v in zip(m[r], m[i], strict=True)]
    return det


def gauss_defect(alpha: float, beta: float, n: int) -> float:
    """E{Z^(2n)} minus its n-point Gauss value: ||p_n||^2 = det H_(n+1) / det H_n (exact).

    H_m is the Hankel matrix of the central moments of X; the result is scaled to Z.
    """
    c, var = _central_moments_fraction(alpha, beta, 2 * n)
    hankel = [[c[i + j] for j in range(n + 1)] for i in range(n + 1)]
    ratio = _det(hankel) / _det([row[:n] for row in hankel[:n]])
    return float(ratio) / float(var) ** n


def exact_standardised_moments(alpha: float, beta: float, kmax: int) -> list[float]:
    """E{Z^k}, k = 0..kmax, Z = (X - E X) / std X, X ~ Beta(alpha, beta), in exact arithmetic.

    The float alpha, beta are taken exactly (Fraction); the raw moments
    E{X^j} = prod_{i<j} (alpha + i) / (alpha + beta + i) are combined without round-off, so the
    central moments carry no cancellation error even when std X / E X ~ 1e-3.
    """
    central, var = _central_moments_fraction(alpha, beta, kmax)
    return [float(c) / float(var) ** (k / 2) for k, c in enumerate(central)]


# ---------------------------------------------------------------------------- parameters


def test_alpha_beta_hand_values() -> None:
    # x = 570/670 = 57/67, delta_X = sigma / 570 kN:
    # sigma = 5 kN: alpha = (10/67) 114^2 - 57/67 = 129903/67, beta = alpha 10/57 = 22790/67
    # sigma = 1 kN: alpha = (10/67) 570^2 - 57/67 = 3248943/67, beta = 569990/67
    law5, law1 = seed_law(5e3), seed_law(1e3)
    assert law5.x == pytest.approx(57 / 67, rel=1e-15)
    assert law5.delta_x == pytest.approx(1 / 114, rel=1e-15)
    assert law5.alpha == pytest.approx(129903 / 67, rel=1e-13)
    assert law5.beta == pytest.approx(22790 / 67, rel=1e-13)
    assert law1.alpha == pytest.approx(3248943 / 67, rel=1e-13)
    assert law1.beta == pytest.approx(569990 / 67, rel=1e-13)
    assert beta_parameters(W1, W2, W0, 5e3) == (law5.alpha, law5.beta)
    for law in (law1, law5):
        a, b = spec_alpha_beta(W1, W2, W0, law.sigma)
        assert law.alpha == pytest.approx(a, rel=1e-13)
        assert law.beta == pytest.approx(b, rel=1e-13)


CASES = [
    (978e3, 1e3),
    (978e3, 5e3),
    (978e3, 20e3),
    (978e3, 50e3),
    (978e3, 62.9e3),
    (500e3, 20e3),  # x < 1/2: the alpha bound binds
    (743e3, 120e3),
]


@pytest.mark.parametrize(("w0", "sigma"), CASES)
def test_parameters_reproduce_mean_and_std(w0: float, sigma: float) -> None:
    law = HookLoadBeta(W1, W2, w0, sigma)
    ref = stats.beta(law.alpha, law.beta, loc=W1, scale=SPAN)
    assert ref.mean() == pytest.approx(w0, rel=1e-12)
    assert ref.std() == pytest.approx(sigma, rel=1e-12)
    assert law.scipy.mean() == pytest.approx(w0, rel=1e-12)
    assert law.scipy.std() == pytest.approx(sigma, rel=1e-12)
    assert law.scipy.support() == (W1, W2)
    assert law.alpha > 2 and law.beta > 2
    assert law.mean == w0 and law.std == sigma
    assert law.delta == sigma / w0
    assert law.delta_x == pytest.approx(law.delta * w0 / (w0 - W1), rel=1e-15)
    assert law.x == pytest.approx((w0 - W1) / SPAN, rel=1e-15)


def test_fields_are_floats() -> None:
    law = HookLoadBeta(408000, 1078000, np.float64(978000), 5000)
    assert law == seed_law(5e3)
    assert all(type(getattr(law, f)) is float for f in ("w1", "w2", "w0", "sigma"))


# ---------------------------------------------------------------------------- max sigma


def test_max_sigma_seed_closed_form_and_numerical_root() -> None:
    smax = max_sigma(W1, W2, W0)
    assert smax == pytest.approx(SEED_MAX_SIGMA, rel=1e-14)
    assert 62.9e3 < smax < 63e3

    def margin(sigma: float) -> float:
        return min(spec_alpha_beta(W1, W2, W0, sigma)) - 2.0

    root = brentq(margin, 1e3, 300e3, xtol=1e-9, rtol=4 * EPS)
    assert smax == pytest.approx(root, rel=1e-12)
    # x = 57/67 > 1/2: beta is the one reaching 2
    assert spec_alpha_beta(W1, W2, W0, root)[1] == pytest.approx(2.0, rel=1e-9)
    assert seed_law(1e3).max_sigma == smax


@pytest.mark.parametrize("w0", [450e3, 500e3, 743e3, 1000e3, 1070e3])
def test_max_sigma_other_means(w0: float) -> None:
    def margin(sigma: float) -> float:
        return min(spec_alpha_beta(W1, W2, w0, sigma)) - 2.0

    root = brentq(margin, 1.0, SPAN, xtol=1e-9, rtol=4 * EPS)
    assert max_sigma(W1, W2, w0) == pytest.approx(root, rel=1e-12)


def test_sigma_too_large_message_states_the_bound() -> None:
    with pytest.raises(ValueError, match=r"^sigma: got 70000 N for w0 = 978000 N, expected") as e:
        seed_law(70e3)
    msg = str(e.value)
    assert "must both exceed 2" in msg and "docs/model.md section 8" in msg
    bound = float(re.search(r"expected 0 < sigma < ([0-9.e+]+) N", msg).group(1))
    assert bound == pytest.approx(SEED_MAX_SIGMA, rel=1e-9)  # printed to 9 digits
    a, b = spec_alpha_beta(W1, W2, W0, 70e3)
    assert f"alpha = {a:.6g}" in msg and f"beta = {b:.6g}" in msg
    # the stated bound is the right one: just below constructs, just above raises
    smax = max_sigma(W1, W2, W0)
    law = seed_law(smax * (1 - 1e-9))
    assert law.beta == pytest.approx(2.0, abs=1e-7) and law.beta > 2
    with pytest.raises(ValueError, match=r"^sigma: got 62915\.\d+ N for w0 = 978000 N"):
        seed_law(smax * (1 + 1e-9))


def test_sigma_too_large_alpha_bound() -> None:
    # x < 1/2: alpha is the parameter that drops to 2
    w0 = 500e3
    smax = max_sigma(W1, W2, w0)
    law = HookLoadBeta(W1, W2, w0, smax * (1 - 1e-9))
    assert law.alpha == pytest.approx(2.0, abs=1e-7) and law.alpha > 2 and law.beta > 2
    with pytest.raises(ValueError, match=rf"sigma < {smax:.9g} N"):
        HookLoadBeta(W1, W2, w0, smax * (1 + 1e-9))


# ---------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (dict(w0=408e3), r"^w0: got 408000 N, expected w1 < w0 < w2"),
        (dict(w0=300e3), r"^w0: got 300000 N, expected w1 < w0 < w2"),
        (dict(w0=1078e3), r"^w0: got 1078000 N, expected w1 < w0 < w2"),
        (dict(w0=2e6), r"^w0: got 2000000 N, expected w1 < w0 < w2"),
        (dict(sigma=0.0), r"^sigma: got 0 N, expected > 0"),
        (dict(sigma=-5e3), r"^sigma: got -5000 N, expected > 0"),
        (dict(sigma=math.nan), r"^sigma: got nan N, expected a finite number"),
        (dict(sigma=math.inf), r"^sigma: got inf N, expected a finite number"),
        (dict(w0=math.nan), r"^w0: got nan N, expected a finite number"),
        (dict(w1=math.nan), r"^w1: got nan N, expected a finite number"),
        (dict(w2=-math.inf), r"^w2: got -inf N, expected a finite number"),
        (dict(w2=408e3), r"^w2: got 408000 N, expected > w1 = 408000 N"),
        (dict(w2=300e3), r"^w2: got 300000 N, expected > w1 = 408000 N"),
        (dict(sigma="5 kN"), r"^sigma: got '5 kN', expected a finite real number"),
        (dict(w1=True), r"^w1: got True, expected a finite real number"),
    ],
)
def test_invalid_fields(kwargs: dict, pattern: str) -> None:
    fields = dict(w1=W1, w2=W2, w0=W0, sigma=5e3) | kwargs
    with pytest.raises(ValueError, match=pattern):
        HookLoadBeta(**fields)


@pytest.mark.parametrize("rng", [42, None, np.random.RandomState(0), np.random.PCG64(0)])
def test_sample_refuses_non_generator(rng: object) -> None:
    with pytest.raises(TypeError, match=rf"^rng: got {type(rng).__name__} .*expected a numpy"):
        seed_law(5e3).sample(rng, 10)


def test_max_sigma_validation() -> None:
    with pytest.raises(ValueError, match=r"^w0: got 1100000 N, expected w1 < w0 < w2"):
        max_sigma(W1, W2, 1100e3)
    with pytest.raises(ValueError, match=r"^w2: got 400000 N, expected > w1 = 408000 N"):
        max_sigma(W1, 400e3, W0)
    with pytest.raises(ValueError, match=r"^w1: got nan N"):
        max_sigma(math.nan, W2, W0)


@pytest.mark.parametrize("p", [-0.1, 1.5, math.nan, [0.5, 2.0]])
def test_quantile_refuses_bad_probability(p: object) -> None:
    with pytest.raises(ValueError, match=r"^p: got .*expected probabilities in \[0, 1\]"):
        seed_law(5e3).quantile(p)


@pytest.mark.parametrize("n", [0, -1, 2.5, True])
def test_gauss_nodes_refuses_bad_n(n: object) -> None:
    with pytest.raises(ValueError, match=r"^n: got .*expected an integer >= 1"):
        seed_law(5e3).gauss_nodes(n)


# ---------------------------------------------------------------------------- constructors


def test_from_delta() -> None:
    law = HookLoadBeta.from_delta(W1, W2, W0, 5e3 / W0)
    assert law.sigma == pytest.approx(5e3, rel=1e-15)
    assert law.delta == pytest.approx(5e3 / W0, rel=1e-15)
    dmax = SEED_MAX_SIGMA / W0
    with pytest.raises(ValueError, match=r"^delta: got 0\.07 for w0 = 978000 N, expected 0 < d"):
        HookLoadBeta.from_delta(W1, W2, W0, 0.07)
    with pytest.raises(ValueError, match=rf"delta < {dmax:.9g} "):
        HookLoadBeta.from_delta(W1, W2, W0, dmax * (1 + 1e-9))
    assert HookLoadBeta.from_delta(W1, W2, W0, dmax * (1 - 1e-9)).beta > 2
    with pytest.raises(ValueError, match=r"^delta: got -0\.01 "):
        HookLoadBeta.from_delta(W1, W2, W0, -0.01)
    with pytest.raises(ValueError, match=r"^delta: got nan, expected a finite number"):
        HookLoadBeta.from_delta(W1, W2, W0, math.nan)
    with pytest.raises(ValueError, match=r"^w0: got -5 N, expected > 0"):
        HookLoadBeta.from_delta(-10.0, 10.0, -5.0, 0.1)


def test_from_case_seed() -> None:
    case = load_case("ritto2009")
    law = HookLoadBeta.from_case(case, sigma=5e3)
    assert (law.w1, law.w2, law.w0, law.sigma) == (408e3, 1078e3, 978e3, 5e3)
    assert HookLoadBeta.from_case(case, delta=0.01).sigma == pytest.approx(9780.0, rel=1e-15)
    law = HookLoadBeta.from_case(case, sigma=5e3, bit_force=150e3)
    assert law.w0 == 928e3
    with pytest.raises(ValueError, match=r"^sigma, delta: got sigma = None, delta = None, exp"):
        HookLoadBeta.from_case(case)
    with pytest.raises(ValueError, match=r"^sigma, delta: got sigma = 5000\.0, delta = 0\.01"):
        HookLoadBeta.from_case(case, sigma=5e3, delta=0.01)
    with pytest.raises(ValueError, match=r"^bit_force: got 700000 N, expected 0 < f_c < w2 - w1"):
        HookLoadBeta.from_case(case, sigma=5e3, bit_force=700e3)
    with pytest.raises(ValueError, match=r"^bit_force: got -1000 N, expected 0 < f_c"):
        HookLoadBeta.from_case(case, sigma=5e3, bit_force=-1e3)
    with pytest.raises(ValueError, match=r"^sigma: got 70000 N for w0 = 978000 N"):
        HookLoadBeta.from_case(case, sigma=70e3)


# ---------------------------------------------------------------------------- density


@pytest.mark.parametrize("sigma", [50e3, 62e3])
def test_density_vanishes_at_both_ends(sigma: float) -> None:
    # sigma large enough that alpha stays small (18.5, 11.8) and the density does not underflow
    # at 1e-8 of the support from w1
    law = seed_law(sigma)
    a, b = law.alpha, law.beta
    assert law.pdf(W1) == 0.0 and law.pdf(W2) == 0.0
    assert np.all(law.pdf(np.array([W1 - 1e3, W2 + 1e3])) == 0.0)
    eps = 10.0 ** -np.arange(1.0, 9.0)  # decreasing distances to the ends
    for end, sign, exponent, other in ((W1, 1.0, a, b), (W2, -1.0, b, a)):
        w = end + sign * eps * SPAN
        dist = np.abs(w - end)  # the distance actually evaluated (w is rounded)
        p = law.pdf(w)
        assert np.all(p > 0) and np.all(np.diff(p) < 0)
        # the derivative at the end vanishes too: p / d ~ d^(exponent - 2), exponent > 2 (slowly
        # for beta = 2.06 at sigma = 62 kN); monotone once d <= 1e-2 L
        slope = p / dist
        assert np.all(np.diff(slope[1:]) < 0)
        decay = (dist[-1] / dist[1]) ** (exponent - 2) / (1 - eps[1]) ** (other - 1)
        assert slope[-1] / slope[1] == pytest.approx(decay, rel=1e-6)
        # p ~ C d^(exponent - 1) (1 - d/L)^(other - 1): the last decade divides p by
        # (d_7 / d_8)^(exponent - 1) up to 1 + O((other - 1) 1e-7); scipy's rounding of
        # 1 - (w - w1)/L near w2 adds (exponent - 1) eps / 1e-8
        expected = (dist[-2] / dist[-1]) ** (exponent - 1)
        rel = (other - 1) * eps[-2] + (exponent - 1) * 2 * EPS / eps[-1]
        assert p[-2] / p[-1] == pytest.approx(expected, rel=rel)


def test_pdf_cdf_scalar_and_array() -> None:
    law = seed_law(5e3)
    assert isinstance(law.pdf(W0), float) and isinstance(law.cdf(W0), float)
    w = np.linspace(W0 - 20e3, W0 + 20e3, 41)
    assert law.pdf(w).shape == (41,)
    assert np.allclose(law.pdf(w), stats.beta.pdf((w - W1) / SPAN, law.alpha, law.beta) / SPAN)
    assert law.cdf(W1) == 0.0 and law.cdf(W2) == 1.0
    total = integrate.quad(law.pdf, W0 - 40e3, W0 + 40e3, points=[W0], epsabs=0, epsrel=1e-12)
    assert total[0] == pytest.approx(1.0, rel=1e-10)


@pytest.mark.parametrize("sigma", [1e3, 5e3, 50e3])
def test_quantile_cdf_round_trip(sigma: float) -> None:
    law = seed_law(sigma)
    assert law.quantile(0.0) == W1 and law.quantile(1.0) == W2
    assert law.ppf(0.5) == law.quantile(0.5)
    p = np.array([1e-9, 1e-6, 1e-3, 0.01, 0.1, 0.25, 0.5, 0.75, 0.9, 0.99, 1 - 1e-6])
    w = law.quantile(p)
    assert np.all(np.diff(w) > 0) and np.all((w > W1) & (w < W2))
    np.testing.assert_allclose(law.cdf(w), p, rtol=1e-10, atol=0)
    np.testing.assert_allclose(law.quantile(law.cdf(w)), w, rtol=1e-12, atol=0)
    # the median of a near-normal law sits about skewness * sigma / 6 from the mean
    skew = float(law.scipy.stats(moments="s"))
    assert law.quantile(0.5) - W0 == pytest.approx(-skew * sigma / 6, abs=0.02 * sigma)


def test_deviation_sign_convention() -> None:
    law = seed_law(5e3)
    assert law.deviation(W0) == 0.0
    assert law.deviation(W0 + 1e3) == 1e3  # above the mean: the string is lifted
    np.testing.assert_array_equal(law.deviation(np.array([W1, W2])), [W1 - W0, W2 - W0])
    f_c = W2 - W0  # weight on bit = w2 - W_0 = f_c - deviation
    assert W2 - (W0 + 1e3) == f_c - law.deviation(W0 + 1e3)


# ---------------------------------------------------------------------------- sampling


@pytest.mark.parametrize("sigma", [5e3, 50e3])
def test_samples_pass_kolmogorov_smirnov(sigma: float) -> None:
    law = seed_law(sigma)
    w = law.sample(np.random.default_rng(20090101), 20000)
    assert w.shape == (20000,) and np.all((w > W1) & (w < W2))
    assert stats.kstest(w, law.cdf).pvalue > 0.01
    wrong = seed_law(1.2 * sigma)  # the test can fail: a 20 % wider law is rejected
    assert stats.kstest(w, wrong.cdf).pvalue < 1e-3
    assert np.mean(w) == pytest.approx(W0, abs=5 * sigma / math.sqrt(w.size))


def test_sample_is_the_mapped_beta_draw() -> None:
    law = seed_law(5e3)
    w = law.sample(np.random.default_rng(7), (3, 4))
    x = np.random.default_rng(7).beta(law.alpha, law.beta, size=(3, 4))
    np.testing.assert_array_equal(w, W1 + SPAN * x)
    assert isinstance(law.sample(np.random.default_rng(7)), float)


def test_realisation_rng_definition() -> None:
    a = realisation_rng(3, 17).random(5)
    b = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(17,))).random(5)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(TypeError, match=r"^index: got -1, expected an integer >= 0"):
        realisation_rng(3, -1)
    with pytest.raises(TypeError, match=r"^seed: got 1\.5, expected an integer >= 0"):
        realisation_rng(1.5, 0)


def test_sample_realisations_independent_of_batching() -> None:
    law = seed_law(5e3)
    seed = 12345
    whole = law.sample_realisations(seed, range(100))
    assert whole.shape == (100,)
    order = np.random.default_rng(0).permutation(100)
    batched = np.empty(100)
    for start in range(0, 100, 7):
        idx = order[start : start + 7]
        batched[idx] = law.sample_realisations(seed, idx)
    np.testing.assert_array_equal(batched, whole)  # bit for bit
    np.testing.assert_array_equal(law.sample_realisations(seed, 100), whole)
    for k in (0, 41, 99):  # the hook load is the first draw of the realisation's stream
        assert whole[k] == law.sample(realisation_rng(seed, k))
        assert law.sample_realisations(seed, [k])[0] == whole[k]
    other = law.sample_realisations(seed + 1, range(100))
    assert not np.any(other == whole)
    assert np.unique(whole).size == 100
    with pytest.raises(TypeError, match=r"^index: got -3"):
        law.sample_realisations(seed, [1, -3])


def test_sample_realisations_distribution() -> None:
    law = seed_law(50e3)
    w = law.sample_realisations(2009, range(20000))
    assert stats.kstest(w, law.cdf).pvalue > 0.01
    assert stats.kstest(w, seed_law(60e3).cdf).pvalue < 1e-3


# ---------------------------------------------------------------------------- quadrature


@pytest.mark.parametrize("sigma", [1e3, 5e3, 50e3])
def test_gauss_nodes_exact_for_polynomials(sigma: float) -> None:
    law = seed_law(sigma)
    exact = exact_standardised_moments(law.alpha, law.beta, 21)
    mean, var, skew, kurt = law.scipy.stats(moments="mvsk")
    assert exact[1] == pytest.approx(0.0, abs=1e-15)
    assert exact[2] == pytest.approx(1.0, rel=1e-14)
    assert exact[3] == pytest.approx(float(skew), rel=1e-12)
    assert exact[4] == pytest.approx(float(kurt) + 3.0, rel=1e-12)
    for n in range(1, 11):
        w, wt = law.gauss_nodes(n)
        assert w.shape == wt.shape == (n,)
        assert np.all(wt > 0) and abs(wt.sum() - 1.0) <= 4 * n * EPS
        assert np.all((w > W1) & (w < W2)) and np.all(np.diff(w) > 0)
        z = (w - W0) / sigma
        # Round-off: z carries the spacing of W (~1e-10 N) over sigma, so a degree-k moment
        # carries about k of those; moments are compared on the scale E{|Z|^k}
        # <= max(1, E{Z^(k+1)}) (k odd).
        dz = 4 * np.spacing(W2) / sigma + 8 * n * EPS
        for k in range(2 * n):
            scale = max(1.0, exact[k + k % 2])
            assert abs(wt @ z**k - exact[k]) <= (k * dz + 4 * EPS) * scale, (n, k)
        # degree 2n is not exact: the rule misses exactly ||p_n||^2 (p_n the monic orthogonal
        # polynomial), far above the tolerance above, so that check can fail
        defect = gauss_defect(law.alpha, law.beta, n)
        tol = (2 * n * dz + 4 * EPS) * exact[2 * n]
        assert defect > 1e3 * tol
        assert exact[2 * n] - wt @ z ** (2 * n) == pytest.approx(defect, abs=tol)


def test_gauss_one_node_is_the_mean() -> None:
    w, wt = seed_law(5e3).gauss_nodes(1)
    assert w.tolist() == [W0] and wt.tolist() == [1.0]


@pytest.mark.parametrize("sigma", [5e3, 50e3])
def test_gauss_nodes_agree_with_roots_jacobi(sigma: float) -> None:
    # an independent implementation, where it does not overflow (alpha + beta < ~2600)
    from scipy.special import roots_jacobi

    law = seed_law(sigma)
    for n in (2, 5, 10):
        t, wj = roots_jacobi(n, law.beta - 1, law.alpha - 1)  # weight (1-t)^a (1+t)^b
        w, wt = law.gauss_nodes(n)
        np.testing.assert_allclose(
            (w - W0) / sigma, (W1 + SPAN * (1 + t) / 2 - W0) / sigma, atol=1e-12, rtol=0
        )
        np.testing.assert_allclose(wt, wj / wj.sum(), rtol=1e-10, atol=1e-15)


def _reference_expectation(law: HookLoadBeta, g) -> float:
    """E{g(Z)} by scipy.integrate.quad of g times the density in the standardised variable Z.

    The density is normalised by quad as well (p ~ (X/x)^(alpha-1) ((1-X)/(1-x))^(beta-1)):
    scipy's normalising constant B(alpha, beta) loses ~1e-11 in log for alpha ~ 5e4.
    """
    a, b, x, sigma = law.alpha, law.beta, law.x, law.sigma
    s = sigma / SPAN
    zlo, zhi = (W1 - W0) / sigma, (W2 - W0) / sigma

    def shape(z: float) -> float:
        if not zlo < z < zhi:
            return 0.0
        return math.exp((a - 1) * math.log1p(s * z / x) + (b - 1) * math.log1p(-s * z / (1 - x)))

    cuts = [zlo] + [c for c in (-40, -20, -10, -5, -2, 0, 2, 5, 10, 20, 40) if zlo < c < zhi]
    cuts.append(zhi)

    def integral(f) -> float:
        return sum(
            integrate.quad(f, lo, hi, epsabs=1e-300, epsrel=1e-13, limit=200)[0]
            for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)
        )

    return integral(lambda z: g(z) * shape(z)) / integral(shape)


@pytest.mark.parametrize("sigma", [1e3, 5e3, 50e3, 62e3])
def test_gauss_converges_for_smooth_function(sigma: float) -> None:
    law = seed_law(sigma)
    ref = _reference_expectation(law, math.exp)
    # the quad reference reproduces the density's own moments
    assert _reference_expectation(law, lambda z: z * z) == pytest.approx(1.0, rel=1e-12)
    errors = [
        abs(law.expectation(lambda w: np.exp((w - W0) / sigma), n) / ref - 1) for n in range(1, 13)
    ]
    assert errors[0] > 0.1  # a one-point rule misses the spread
    for n in range(1, 12):
        if errors[n - 1] > 1e-12:  # geometric-or-faster convergence down to round-off
            assert errors[n] < 0.5 * errors[n - 1], (n, errors)
    assert errors[-1] < 1e-12, errors


def test_expectation_shapes() -> None:
    law = seed_law(5e3)
    assert law.expectation(lambda w: w, 3) == pytest.approx(W0, rel=1e-15)
    assert law.expectation(lambda w: (w - W0) ** 2, 3) == pytest.approx(25e6, rel=1e-12)
    both = law.expectation(lambda w: np.stack([w - W0, ((w - W0) / 5e3) ** 2], axis=1), 4)
    assert both.shape == (2,)
    np.testing.assert_allclose(both, [0.0, 1.0], atol=1e-9)
    with pytest.raises(ValueError, match=r"^g: got output of shape \(\), expected \(4, \.\.\.\)"):
        law.expectation(lambda w: 1.0, 4)


# ---------------------------------------------------------------------------- storage


def test_dict_round_trip() -> None:
    law = seed_law(5e3)
    data = law.to_dict()
    assert data == {"kind": "hook_load_beta", "w1": W1, "w2": W2, "w0": W0, "sigma": 5e3}
    assert HookLoadBeta.from_dict(data) == law
    assert HookLoadBeta.from_dict(json.loads(json.dumps(data))) == law
    odd = HookLoadBeta(407123.456789, 1078000.1, 977654.321, 1234.56789)
    assert HookLoadBeta.from_dict(json.loads(json.dumps(odd.to_dict()))) == odd
    with pytest.raises(ValueError, match=r"^kind: got 'normal', expected 'hook_load_beta'"):
        HookLoadBeta.from_dict(data | {"kind": "normal"})
    with pytest.raises(ValueError, match=r"^keys: got missing \['sigma'\], unknown \['alpha'\]"):
        HookLoadBeta.from_dict({"w1": W1, "w2": W2, "w0": W0, "alpha": 3.0})
    with pytest.raises(ValueError, match=r"^sigma: got 70000 N"):
        HookLoadBeta.from_dict(data | {"sigma": 70e3})
