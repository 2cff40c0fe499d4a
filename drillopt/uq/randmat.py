"""Random matrices for model uncertainty: the nonparametric approach (docs/uncertainty.md).

Soize's nonparametric probabilistic approach (Soize, Probabilistic Engineering Mechanics 15, 2000;
Computer Methods in Applied Mechanics and Engineering 194, 2005; *Uncertainty Quantification*,
2017, ch. 5), used for the drill-string by Ritto, Soize and Sampaio (2009, 2010), replaces a
reduced matrix A (mass, damping or stiffness) by a random matrix of mean A whose law is the
maximum-entropy law of the positive-definite matrices with a given mean and E{ln det} finite.

The germ. The ensemble SG+ of random n x n positive-definite matrices with E{G} = I and
dispersion delta = (E{||G - I||_F^2} / n)^(1/2) is built as G = L^T L, L upper triangular with
independent entries (Soize 2000):

- L_jk = sigma U_jk for j < k, U_jk ~ N(0, 1);
- L_jj = sigma sqrt(2 V_j), V_j ~ Gamma(shape (n + 1)/(2 delta^2) + (1 - j)/2, scale 1),
  j = 1..n;
- sigma = delta / sqrt(n + 1).

Then E{G_jj} = sigma^2 ((j - 1) + 2 E{V_j}) = 1, Var G_jk = sigma^2 (1 + delta_jk), and
0 < delta < sqrt((n + 1)/(n + 5)) keeps E{||G^-1||^2} finite (Soize 2000); a larger delta is
refused. The law of G is invariant under G -> Q^T G Q (its density depends on det G and tr G
only), so the law of L_A^T G L_A below does not depend on which factor of A is used.

The random matrix. For a nominal symmetric positive-definite A = L_A^T L_A (Cholesky),
A_rand = L_A^T G L_A has mean A and dispersion
delta_A^2 = E{||A_rand - A||_F^2}/||A||_F^2 = delta^2/(n + 1) (1 + (tr A)^2 / tr(A^2)).
Rigid-body modes: a positive semi-definite nominal of rank r < n (the reduced stiffness has zero
rows and columns for the rigid modes) is factored A = L_A^T L_A with L_A of size r x n (the
eigenvectors of the positive eigenvalues, scaled by their square roots; Soize 2005), and the
germ is r x r. Every sample is then positive semi-definite with the same null space: the rigid
modes stay rigid (A_rand v = 0 for A v = 0), and in modal coordinates the rigid rows stay zero;
the randomness acts on the elastic part only.

Draws: :meth:`SGPlus.sample` takes from the Generator first the standard normals (the strict
upper triangle, row by row, of each sample), then the Gamma variables; same seed, same samples.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["RandomMatrix", "SGPlus", "max_dispersion"]

_REF = "Soize 2000; docs/uncertainty.md"


def max_dispersion(n: int) -> float:
    """sqrt((n + 1)/(n + 5)): the supremum of the germ's admissible dispersion (Soize 2000).

    Parameters
    ----------
    n : int
        Size of the germ, >= 1.
    """
    return math.sqrt((n + 1.0) / (n + 5.0))


def _check_rng(rng: Any) -> None:
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng: got {type(rng).__name__} {rng!r}, expected a numpy.random.Generator "
            "(np.random.default_rng(seed) or drillopt.uq.realisation_rng(seed, index))"
        )


def _check_delta(label: str, delta: Any, n: int) -> float:
    if isinstance(delta, bool) or not isinstance(delta, numbers.Real) or not math.isfinite(delta):
        raise ValueError(f"{label}: got {delta!r}, expected a finite real number ({_REF})")
    bound = max_dispersion(n)
    if not 0.0 < delta < bound:
        raise ValueError(
            f"{label}: got {float(delta):.9g}, expected 0 < delta < sqrt((n + 1)/(n + 5)) = "
            f"{bound:.9g} for n = {n} (above it E{{||G^-1||^2}} is infinite; {_REF})"
        )
    return float(delta)


@dataclass(frozen=True)
class SGPlus:
    """The germ ensemble SG+ of n x n positive-definite random matrices, mean I, dispersion delta.

    G = L^T L with L upper triangular: L_jk = sigma U_jk (j < k), L_jj = sigma sqrt(2 V_j),
    V_j ~ Gamma((n + 1)/(2 delta^2) + (1 - j)/2, 1), sigma = delta/sqrt(n + 1) (Soize 2000).

    Parameters
    ----------
    n : int
        Size, >= 1.
    delta : float
        Dispersion (E{||G - I||_F^2}/n)^(1/2), 0 < delta < :func:`max_dispersion` ``(n)``.

    Raises
    ------
    ValueError
        If n < 1 or delta is outside ]0, sqrt((n + 1)/(n + 5))[ (the message gives the bound).
    """

    n: int
    delta: float

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, numbers.Integral) or self.n < 1:
            raise ValueError(f"n: got {self.n!r}, expected an integer >= 1")
        object.__setattr__(self, "n", int(self.n))
        object.__setattr__(self, "delta", _check_delta("delta", self.delta, self.n))

    @property
    def sigma(self) -> float:
        """sigma = delta / sqrt(n + 1)."""
        return self.delta / math.sqrt(self.n + 1.0)

    @property
    def shapes(self) -> np.ndarray:
        """Gamma shapes (n + 1)/(2 delta^2) + (1 - j)/2 of V_1..V_n (all > 0 under the bound)."""
        j = np.arange(1, self.n + 1, dtype=float)
        return (self.n + 1.0) / (2.0 * self.delta**2) + (1.0 - j) / 2.0

    def sample_factor(
        self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None
    ) -> np.ndarray:
        """Draws of the upper-triangular factor L, shape ``size + (n, n)``.

        The normals (strict upper triangle, row by row) are drawn first, then the Gamma
        variables, each of shape ``size + (...)``.
        """
        _check_rng(rng)
        shape = () if size is None else ((size,) if isinstance(size, numbers.Integral) else size)
        shape = tuple(int(s) for s in shape)
        n, sig = self.n, self.sigma
        iu = np.triu_indices(n, 1)
        u = rng.standard_normal(shape + (iu[0].size,))
        v = rng.gamma(self.shapes, 1.0, size=shape + (n,))
        factor = np.zeros(shape + (n, n))
        factor[..., iu[0], iu[1]] = sig * u
        diag = np.arange(n)
        factor[..., diag, diag] = sig * np.sqrt(2.0 * v)
        return factor

    def sample(
        self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None
    ) -> np.ndarray:
        """Draws of G = L^T L, shape ``size + (n, n)`` (``(n, n)`` for size None).

        Parameters
        ----------
        rng : numpy.random.Generator
            The random stream.
        size : int or tuple of int, optional
            Number (shape) of samples.
        """
        factor = self.sample_factor(rng, size)
        return np.swapaxes(factor, -1, -2) @ factor

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": "sg_plus", "n": ..., "delta": ...}``."""
        return {"kind": "sg_plus", "n": self.n, "delta": self.delta}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SGPlus:
        """Inverse of :meth:`to_dict`, validated."""
        data = dict(data)
        if data.pop("kind", "sg_plus") != "sg_plus" or set(data) != {"n", "delta"}:
            raise ValueError(f"data: got {data!r}, expected keys n, delta (kind 'sg_plus')")
        return cls(n=data["n"], delta=data["delta"])


def _factor(nominal: np.ndarray, name: str, tol: float) -> np.ndarray:
    """L (r x n) with nominal = L^T L.

    Rows and columns below ``tol`` x max |A| (rigid modes in modal coordinates) get exactly zero
    columns of L; the rest is factored by Cholesky if its eigenvalues all exceed ``tol`` x the
    largest, else by its eigen factor sqrt(lambda_i) v_i^T over those that do (Soize 2005).
    """
    scale = float(np.max(np.abs(nominal)))
    if scale == 0.0:
        raise ValueError(f"{name}.nominal: got the zero matrix, expected a nonzero PSD matrix")
    live = np.max(np.abs(nominal), axis=1) > tol * scale
    sub = nominal[np.ix_(live, live)]
    lam, vec = np.linalg.eigh(sub)
    if lam[0] < -tol * lam[-1]:
        raise ValueError(
            f"{name}.nominal: got smallest eigenvalue {lam[0]:.6g} (largest {lam[-1]:.6g}), "
            f"expected a positive semi-definite matrix (eigenvalues >= -{tol:g} x largest)"
        )
    if lam[0] > tol * lam[-1]:
        lsub = np.linalg.cholesky(sub).T
    else:
        keep = lam > tol * lam[-1]
        lsub = np.sqrt(lam[keep])[:, None] * vec[:, keep].T
    factor = np.zeros((lsub.shape[0], nominal.shape[0]))
    factor[:, live] = lsub
    return factor


@dataclass(frozen=True, eq=False)
class RandomMatrix:
    """Random reduced matrix L_A^T G L_A of mean ``nominal`` (Soize 2000, 2005).

    ``nominal`` = L_A^T L_A: Cholesky when positive definite; otherwise (rigid-body modes) zero
    rows/columns (below ``tol`` x max |A|) get zero columns of L_A and the rest its Cholesky or
    eigen factor (eigenvalues <= ``tol`` x the largest counting as zero), and the germ
    G ~ SG+(r, delta) acts on the elastic part only: every sample keeps the nominal's null space
    (the rigid modes stay rigid, zero rows stay zero) and is positive semi-definite.

    Parameters
    ----------
    nominal : array_like
        Symmetric positive (semi-)definite n x n matrix (e.g. the reduced stiffness).
    delta : float
        Dispersion of the germ, 0 < delta < sqrt((r + 1)/(r + 5)) (r the rank).
    name : str
        Used in messages (``"<name>.delta: got ..."``), e.g. ``"K"``.
    tol : float
        Relative eigenvalue threshold of the rank, and of the symmetry check.

    Raises
    ------
    ValueError
        If nominal is not square, symmetric or positive semi-definite, or delta is out of range.
    """

    nominal: np.ndarray
    delta: float
    name: str = "A"
    tol: float = 1e-12

    def __post_init__(self) -> None:
        a = np.array(self.nominal, dtype=float)
        if a.ndim != 2 or a.shape[0] != a.shape[1] or not np.all(np.isfinite(a)):
            raise ValueError(
                f"{self.name}.nominal: got shape {a.shape}, expected a finite square matrix"
            )
        scale = float(np.max(np.abs(a))) if a.size else 0.0
        asym = float(np.max(np.abs(a - a.T))) if a.size else 0.0
        if asym > 1e3 * self.tol * scale:
            raise ValueError(
                f"{self.name}.nominal: got max |A - A^T| = {asym:.3g} (max |A| = {scale:.3g}), "
                "expected a symmetric matrix"
            )
        a = 0.5 * (a + a.T)
        a.setflags(write=False)
        factor = _factor(a, self.name, self.tol)
        factor.setflags(write=False)
        object.__setattr__(self, "nominal", a)
        object.__setattr__(self, "_lfac", factor)
        object.__setattr__(
            self, "_germ", SGPlus(n=factor.shape[0], delta=self._delta_checked(factor.shape[0]))
        )

    def _delta_checked(self, r: int) -> float:
        return _check_delta(f"{self.name}.delta", self.delta, r)

    @property
    def size(self) -> int:
        """n, the matrix size."""
        return self.nominal.shape[0]

    @property
    def rank(self) -> int:
        """r, the germ's size (n when positive definite)."""
        return self._lfac.shape[0]

    @property
    def factor(self) -> np.ndarray:
        """L_A (r x n), nominal = L_A^T L_A (read-only)."""
        return self._lfac

    @property
    def germ(self) -> SGPlus:
        """The germ ensemble SG+(r, delta)."""
        return self._germ

    @property
    def mean(self) -> np.ndarray:
        """E{A_rand} = L_A^T L_A, the nominal (to rounding and the dropped eigenvalues)."""
        return self._lfac.T @ self._lfac

    @property
    def dispersion(self) -> float:
        """delta_A = (E{||A_rand - A||_F^2}/||A||_F^2)^(1/2)
        = delta/sqrt(r + 1) (1 + (tr A)^2/tr(A^2))^(1/2) (Soize 2000)."""
        m = self.mean
        return (
            self.delta
            / math.sqrt(self.rank + 1.0)
            * math.sqrt(1.0 + np.trace(m) ** 2 / np.sum(m * m))
        )

    def sample(
        self, rng: np.random.Generator, size: int | tuple[int, ...] | None = None
    ) -> np.ndarray:
        """Draws L_A^T G L_A, shape ``size + (n, n)``, G from :meth:`SGPlus.sample`.

        Parameters
        ----------
        rng : numpy.random.Generator
            The random stream.
        size : int or tuple of int, optional
            Number (shape) of samples.
        """
        g = self._germ.sample(rng, size)
        out = self._lfac.T @ g @ self._lfac
        return 0.5 * (out + np.swapaxes(out, -1, -2))

    def to_dict(self) -> dict[str, Any]:
        """Plain data: kind, name, delta, tol and the nominal as nested lists."""
        return {
            "kind": "random_matrix",
            "name": self.name,
            "delta": self.delta,
            "tol": self.tol,
            "nominal": self.nominal.tolist(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RandomMatrix:
        """Inverse of :meth:`to_dict`, validated."""
        data = dict(data)
        kind = data.pop("kind", "random_matrix")
        keys = {"name", "delta", "tol", "nominal"}
        if kind != "random_matrix" or not {"delta", "nominal"} <= set(data) <= keys:
            raise ValueError(
                f"data: got kind {kind!r}, keys {sorted(data)}, expected kind 'random_matrix' "
                f"and keys {sorted(keys)} (delta and nominal required)"
            )
        return cls(**data)
