"""Tests of the random matrices of drillopt.uq.randmat (docs/uncertainty.md)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drillopt.uq.randmat import RandomMatrix, SGPlus, max_dispersion

N = 20_000


def _spd(n: int, seed: int = 3) -> np.ndarray:
    a = np.random.default_rng(seed).standard_normal((n, n))
    return a @ a.T + n * np.eye(n)


def _within(sample: np.ndarray, expected, sigmas: float = 4.0) -> bool:
    """Sample mean within ``sigmas`` standard errors of ``expected`` (elementwise)."""
    se = sample.std(axis=0, ddof=1) / math.sqrt(sample.shape[0])
    return bool(np.all(np.abs(sample.mean(axis=0) - expected) <= sigmas * se + 1e-15))


@pytest.mark.parametrize("n, delta", [(1, 0.3), (4, 0.4), (8, 0.7)])
def test_germ_mean_is_the_identity_and_entries_have_the_stated_variance(n, delta):
    germ = SGPlus(n, delta)
    g = germ.sample(np.random.default_rng(11), N)
    assert g.shape == (N, n, n)
    assert _within(g, np.eye(n))
    # Var G_jk = sigma^2 (1 + delta_jk), sigma^2 = delta^2 / (n + 1)
    var = germ.sigma**2 * (1.0 + np.eye(n))
    assert _within((g - np.eye(n)) ** 2, var)


@pytest.mark.parametrize("n, delta", [(2, 0.2), (5, 0.5), (10, 0.8)])
def test_germ_dispersion_is_delta(n, delta):
    g = SGPlus(n, delta).sample(np.random.default_rng(5), N)
    d2 = np.sum((g - np.eye(n)) ** 2, axis=(1, 2)) / n  # ||G - I||_F^2 / n per sample
    se = d2.std(ddof=1) / math.sqrt(N)
    assert abs(d2.mean() - delta**2) < 4 * se
    # and the test can tell: a 10 % larger delta is far outside
    assert abs(d2.mean() - (1.1 * delta) ** 2) > 4 * se


@pytest.mark.parametrize("n", [1, 3, 12])
def test_every_germ_sample_is_positive_definite_up_to_the_bound(n):
    delta = 0.99 * max_dispersion(n)
    g = SGPlus(n, delta).sample(np.random.default_rng(2), 5000)
    assert np.all(np.linalg.eigvalsh(g)[:, 0] > 0)
    np.testing.assert_array_equal(g, np.swapaxes(g, 1, 2))


def test_germ_factor_is_upper_triangular_with_positive_diagonal():
    factor = SGPlus(4, 0.5).sample_factor(np.random.default_rng(0), 3)
    assert factor.shape == (3, 4, 4)
    assert np.all(np.tril(factor, -1) == 0) and np.all(np.diagonal(factor, 0, 1, 2) > 0)


@pytest.mark.parametrize("n", [1, 4, 20])
def test_delta_above_the_bound_is_refused_with_the_bound(n):
    bound = math.sqrt((n + 1) / (n + 5))
    assert max_dispersion(n) == bound
    SGPlus(n, 0.999 * bound)
    for bad in (bound, 1.01 * bound, 2.0):
        with pytest.raises(
            ValueError,
            match=rf"delta: got .*sqrt\(\(n \+ 1\)/\(n \+ 5\)\) = "
            rf"{bound:.9g} for n = {n}",
        ):
            SGPlus(n, bad)
    for bad in (0.0, -0.1, math.nan, "0.2"):
        with pytest.raises(ValueError, match="delta: got"):
            SGPlus(n, bad)


@pytest.mark.parametrize("n", [0, -1, 2.0, True])
def test_germ_size_is_checked(n):
    with pytest.raises(ValueError, match="n: got"):
        SGPlus(n, 0.1)


def test_shapes_are_the_stated_gamma_shapes():
    germ = SGPlus(3, 0.5)
    np.testing.assert_allclose(germ.shapes, [8.0, 7.5, 7.0])  # 4/(2 0.25) + (1 - j)/2
    assert germ.sigma == pytest.approx(0.25)


# ---------------------------------------------------------------------- random reduced matrices


def test_random_matrix_has_the_nominal_mean_and_the_predicted_dispersion():
    a = _spd(5)
    rm = RandomMatrix(a, 0.3, name="M")
    assert rm.rank == 5
    np.testing.assert_allclose(rm.factor.T @ rm.factor, a, rtol=1e-13)
    assert np.all(np.tril(rm.factor, -1) == 0)  # the Cholesky factor
    s = rm.sample(np.random.default_rng(9), N)
    assert _within(s, a)
    d2 = np.sum((s - a) ** 2, axis=(1, 2)) / np.sum(a * a)
    se = d2.std(ddof=1) / math.sqrt(N)
    # delta_A^2 = delta^2/(n + 1) (1 + (tr A)^2 / tr(A^2))
    expected = 0.09 / 6 * (1 + np.trace(a) ** 2 / np.sum(a * a))
    assert rm.dispersion**2 == pytest.approx(expected, rel=1e-13)
    assert abs(d2.mean() - expected) < 4 * se
    assert np.all(np.linalg.eigvalsh(s)[:, 0] > 0)


def _modal_stiffness() -> np.ndarray:
    """Reduced stiffness in modal coordinates: modes 0 and 3 rigid (zero rows and columns)."""
    k = np.zeros((6, 6))
    elastic = [1, 2, 4, 5]
    k[np.ix_(elastic, elastic)] = _spd(4, seed=8)
    return k


def test_rigid_modes_stay_rigid_and_the_elastic_part_is_random():
    k = _modal_stiffness()
    rm = RandomMatrix(k, 0.5, name="K")
    assert rm.rank == 4 and rm.germ.n == 4
    s = rm.sample(np.random.default_rng(4), N)
    for r in (0, 3):
        assert np.all(s[:, r, :] == 0.0) and np.all(s[:, :, r] == 0.0)
    elastic = np.ix_([1, 2, 4, 5], [1, 2, 4, 5])
    block = s[(slice(None), *elastic)]
    assert np.all(np.linalg.eigvalsh(block)[:, 0] > 0)
    assert np.std(block[:, 0, 0]) > 0.05 * k[1, 1]
    assert _within(s[(slice(None), *elastic)], k[elastic])


def test_a_rotated_semi_definite_matrix_keeps_its_null_space():
    q, _ = np.linalg.qr(np.random.default_rng(1).standard_normal((5, 5)))
    lam = np.array([0.0, 1.0, 2.0, 5.0, 30.0])
    k = (q * lam) @ q.T
    k = 0.5 * (k + k.T)
    rm = RandomMatrix(k, 0.4)
    assert rm.rank == 4
    s = rm.sample(np.random.default_rng(6), 2000)
    v = q[:, 0]  # the rigid mode
    assert np.max(np.linalg.norm(s @ v, axis=1)) < 1e-12 * 30.0
    eig = np.linalg.eigvalsh(s)
    assert np.all(eig[:, 0] > -1e-12 * 30.0) and np.all(eig[:, 1] > 0)
    np.testing.assert_allclose(rm.mean, k, atol=1e-13 * 30.0)


def test_delta_bound_uses_the_rank():
    k = _modal_stiffness()  # rank 4: bound sqrt(5/9) = 0.745
    with pytest.raises(ValueError, match=r"K\.delta: got 0\.75, .* = 0\.745355992 for n = 4"):
        RandomMatrix(k, 0.75, name="K")
    RandomMatrix(_spd(6), 0.75)  # rank 6: bound sqrt(7/11) = 0.798


@pytest.mark.parametrize(
    "nominal, pattern",
    [
        (np.ones((2, 3)), r"K\.nominal: got shape \(2, 3\), expected a finite square"),
        (np.array([[1.0, 2.0], [0.0, 1.0]]), r"K\.nominal: got max \|A - A\^T\| = 2"),
        (np.diag([1.0, -1.0]), r"K\.nominal: got smallest eigenvalue -1 .* positive semi-def"),
        (np.zeros((3, 3)), r"K\.nominal: got the zero matrix"),
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), r"K\.nominal: got shape \(2, 2\), expected a "),
    ],
)
def test_bad_nominal_matrices_are_refused(nominal, pattern):
    with pytest.raises(ValueError, match=pattern):
        RandomMatrix(nominal, 0.1, name="K")


def test_same_seed_same_samples_and_shapes():
    rm = RandomMatrix(_spd(3), 0.2)
    a = rm.sample(np.random.default_rng(42), 4)
    np.testing.assert_array_equal(a, rm.sample(np.random.default_rng(42), 4))
    assert not np.array_equal(a, rm.sample(np.random.default_rng(43), 4))
    assert rm.sample(np.random.default_rng(0)).shape == (3, 3)
    assert rm.sample(np.random.default_rng(0), (2, 5)).shape == (2, 5, 3, 3)
    with pytest.raises(TypeError, match="rng: got int"):
        rm.sample(42)


def test_json_round_trips():
    rm = RandomMatrix(_modal_stiffness(), 0.3, name="K")
    back = RandomMatrix.from_dict(json.loads(json.dumps(rm.to_dict())))
    np.testing.assert_array_equal(back.nominal, rm.nominal)
    assert (back.delta, back.name, back.rank) == (0.3, "K", 4)
    germ = SGPlus(4, 0.2)
    assert SGPlus.from_dict(json.loads(json.dumps(germ.to_dict()))) == germ
    with pytest.raises(ValueError, match="expected kind 'random_matrix'"):
        RandomMatrix.from_dict({"kind": "sg_plus", "delta": 0.1, "nominal": [[1.0]]})
    with pytest.raises(ValueError, match="expected keys n, delta"):
        SGPlus.from_dict({"n": 2})
