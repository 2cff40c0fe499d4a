"""Sobol' indices from a polynomial-chaos expansion (chaospy), fitted by least squares.

The model is expanded in products of orthonormal polynomials of the independent inputs, of
total degree <= order (``chaospy.generate_expansion(order, J(...), normed=True)``), with one of
two germs:

- ``germ="law"`` (the default): chaospy's distribution matching each law, in the standardised
  variable z_j = (X_j - mean_j)/std_j (Xiu and Karniadakis 2002): ``chaospy.Uniform``
  (Legendre), ``chaospy.Beta`` (Jacobi), ``chaospy.Gamma`` (Laguerre), and for the truncated
  exponential, which has no Askey family, a ``chaospy.UserDistribution`` of its density (chaospy
  builds its polynomials by the Stieltjes procedure). A model polynomial in the inputs is then
  represented exactly. The polynomials are checked against the law's own Gauss rule
  (orthonormal to 1e-8, else a ValueError; chaospy's Stieltjes fails for a truncated exponential
  whose mean is within ~1e-5 of a bound).
- ``germ="uniform"``: U_j = F_j(X_j) uniform on [0, 1] (shifted Legendre polynomials), X_j the
  law's quantile of U_j. Any law with a quantile works, but f o Q is less polynomial than f for a
  long-tailed law (the Gamma's quantile is singular at 1): a linear model in a Gamma input needs
  a high order, and the leave-one-out error shows it.

Standardising keeps chaospy's recurrences well conditioned (a hook load in newtons, a Gamma of
cv 0.01). The inputs are independent and each map X_j -> z_j (or U_j) is increasing, so the
Sobol' indices with respect to the germ are those with respect to the inputs. Either way the
points are unit-cube points mapped by the quantiles (:func:`drillopt.uq.sobol.map_unit`), so the
evaluations of a Sobol' design fit an expansion too (:func:`pce_from_design`), with no new runs.

The coefficients are the least-squares fit on the points (point collocation; Hosder et al.
2007), and the indices are read from them (Sudret 2008, Reliab. Eng. Syst. Saf. 93, 964):
with the orthonormal basis psi_a, Var = sum_{a != 0} c_a^2, S_j = the sum over the a with
a_j > 0 only, T_j = the sum over the a with a_j > 0, each / Var. These are what chaospy's
``Sens_m`` and ``Sens_t`` give for the same polynomial (tests/test_pce.py checks it), which are
too slow to call (minutes at order 10 in three inputs). The leave-one-out error is Blatman
and Sudret's (2010, Probab. Eng. Mech. 25, 183): mean((r_i / (1 - h_i))^2) / Var(y), with r the
residuals and h the diagonal of the hat matrix. docs/uncertainty.md, "Global sensitivity:
Sobol indices".
"""

from __future__ import annotations

import json
import math
import numbers
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from drillopt.uq.sobol import SobolDesign, check_laws, map_unit

__all__ = ["GERMS", "PCEResult", "pce_from_design", "pce_indices"]


@dataclass(frozen=True)
class PCEResult:
    """First and total Sobol' indices of a polynomial-chaos surrogate: plain data.

    Attributes
    ----------
    names : tuple of str
        The parameters.
    outputs : dict
        ``{output: {parameter: {"first", "total"}}}``, as in
        :attr:`drillopt.uq.sobol.SobolResult.outputs` (no intervals).
    order : int
        Total degree of the expansion.
    terms : int
        Its number of polynomials, binomial(D + order, order).
    samples : int
        Model evaluations given to the fit.
    seed : int or None
        Seed of the scrambled Sobol' points (None when the points were given).
    loo_error : dict of str to float
        Per output, the relative leave-one-out error of the fit (0 = exact; Blatman and Sudret
        2010).
    mean, variance : dict of str to float
        Per output, the mean and variance of the surrogate.
    dropped : dict of str to int
        Per output, the evaluations left out because they were not finite.
    multi_indices : list of list of int
        The degrees (a_1, ..., a_D) of each polynomial of the orthonormal basis, in chaospy's
        order.
    coefficients : dict of str to list of float
        Per output, the coefficient of each polynomial.
    wall_time_s : float
        Time of the fit (and of the model, when :func:`pce_indices` ran it).
    laws : dict
        Each parameter's law, ``to_dict()``.
    germ : str
        ``"law"`` (polynomials of z_j = (X_j - mean_j)/std_j, orthonormal under the law) or
        ``"uniform"`` (of U_j = F_j(X_j), uniform on [0, 1]).
    """

    names: tuple[str, ...]
    outputs: dict[str, dict[str, dict[str, float]]]
    order: int
    terms: int
    samples: int
    seed: int | None
    loo_error: dict[str, float]
    mean: dict[str, float]
    variance: dict[str, float]
    dropped: dict[str, int]
    multi_indices: list[list[int]]
    coefficients: dict[str, list[float]]
    wall_time_s: float
    laws: dict[str, dict[str, Any]] = field(default_factory=dict)
    germ: str = "law"

    def ranking(self, output: str) -> list[str]:
        """The parameters by decreasing total index of ``output`` (ties in :attr:`names` order)."""
        if output not in self.outputs:
            raise ValueError(f"output: got {output!r}, expected one of {sorted(self.outputs)}")
        return sorted(self.names, key=lambda p: -self.outputs[output][p]["total"])

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: ``{"outputs": {OUTPUT: {PARAM: {"first", "total"}}}, "samples",
        "wall_time_s", ...}`` with the other attributes."""
        return json.loads(self.to_json())

    def to_json(self, indent: int | None = 1) -> str:
        """:meth:`to_dict` as JSON text (floats written exactly)."""
        return json.dumps(
            asdict(self) | {"names": list(self.names)}, indent=indent, allow_nan=False
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PCEResult:
        """The result stored by :meth:`to_dict` (or ``json.loads`` of :meth:`to_json`), exactly."""
        if not isinstance(data, Mapping):
            raise ValueError(f"data: got {type(data).__name__}, expected a mapping")
        d = json.loads(json.dumps(data))
        missing = [f.name for f in fields(cls) if f.name not in d]
        if missing:
            raise ValueError(f"{missing[0]}: missing, expected the keys of PCEResult.to_dict")
        return cls(**({f.name: d[f.name] for f in fields(cls)} | {"names": tuple(d["names"])}))


#: The germs of :func:`pce_indices`.
GERMS = ("law", "uniform")

#: Laws whose polynomials chaospy builds for ``germ="law"``.
_KINDS = ("uniform", "beta", "gamma", "truncated_exponential")


def _germ_laws(laws: Mapping[str, Any], germ: str) -> dict[str, Any]:
    """The laws as drillopt.uq.maxent laws (a HookLoadBeta as its BetaLaw), checked for the germ."""
    from drillopt.uq.maxent import BetaLaw

    out = {}
    for name, law in laws.items():
        kind = law.to_dict().get("kind")
        if kind == "hook_load_beta":
            law, kind = BetaLaw.from_hook_load(law, name), "beta"
        if germ == "law" and kind not in _KINDS:
            raise ValueError(
                f"laws[{name!r}]: got the kind {kind!r}, expected one of {list(_KINDS)} for "
                f"germ='law' (germ='uniform' takes any law with a quantile)"
            )
        out[name] = law
    return out


def _standard_dist(law: Any) -> Any:
    """The chaospy distribution of z = (X - mean)/std for the law of X."""
    import chaospy

    m, s = float(law.mean), float(law.std)
    lo, hi = ((v - m) / s for v in law.support)
    if law.kind == "uniform":
        return chaospy.Uniform(lo, hi)
    if law.kind == "beta":
        return chaospy.Beta(law.alpha, law.beta, lo, hi)
    if law.kind == "gamma":
        k = law.shape
        return chaospy.Gamma(k, 1.0 / math.sqrt(k), -math.sqrt(k))
    # the truncated exponential (no Askey family): chaospy's Stieltjes procedure on its density
    a, b = law.support
    return chaospy.UserDistribution(
        cdf=lambda z: law.cdf(np.clip(m + s * z, a, b)),
        pdf=lambda z: s * law.pdf(np.clip(m + s * z, a, b)),
        lower=lambda: lo,
        upper=lambda: hi,
        ppf=lambda q: (law.quantile(np.clip(q, 0.0, 1.0)) - m) / s,
    )


def _check_orthonormal(name: str, law: Any, dist: Any, order: int) -> None:
    """ValueError unless chaospy's polynomials of ``dist`` are orthonormal under the law's own
    Gauss rule (exact to degree 2 order + 1) to 1e-8."""
    import chaospy

    x, w = law.gauss(order + 1)
    with np.errstate(all="ignore"):
        p = np.asarray(
            chaospy.generate_expansion(order, dist, normed=True)((x - law.mean) / law.std)
        )
        gram = (p * w) @ p.T
    err = float(np.max(np.abs(gram - np.eye(order + 1))))
    if not err < 1e-8:
        raise ValueError(
            f"laws[{name!r}]: got {law!r}, whose order-{order} orthonormal polynomials chaospy "
            f"builds with a Gram error {err:.3g}, expected < 1e-8 (use germ='uniform')"
        )


def _expansion(laws: Mapping[str, Any], order: int, germ: str) -> tuple[Any, np.ndarray]:
    """chaospy's orthonormal expansion of the germ and its multi-indices (P, D)."""
    import chaospy

    if germ == "uniform":
        dists = [chaospy.Uniform(0.0, 1.0) for _ in laws]
    else:
        dists = [_standard_dist(law) for law in laws.values()]
        for (name, law), dist in zip(laws.items(), dists, strict=True):
            if law.kind != "uniform":
                _check_orthonormal(name, law, dist, order)
    expansion = chaospy.generate_expansion(order, chaospy.J(*dists), normed=True)
    # polynomial k has degree a_j in the j-th germ: the largest exponent among its monomials
    used = np.array(expansion.coefficients, dtype=float) != 0.0  # (monomials, P)
    exponents = np.asarray(expansion.exponents, dtype=int)  # (monomials, D)
    alpha = np.where(used[:, :, None], exponents[:, None, :], 0).max(axis=0)
    return expansion, alpha.reshape(len(expansion), len(dists))


def _germ_values(laws: Mapping[str, Any], unit: np.ndarray, germ: str) -> np.ndarray:
    """The germ at the unit points: U itself, or z = (X - mean)/std with X = map_unit(U)."""
    x = map_unit(laws, unit)
    if germ == "uniform":
        return np.asarray(unit, dtype=float)
    m = np.array([law.mean for law in laws.values()], dtype=float)
    s = np.array([law.std for law in laws.values()], dtype=float)
    return (x - m) / s


def _fit(psi: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares coefficients and the relative leave-one-out error (SVD, rank-revealing)."""
    u, s, vt = np.linalg.svd(psi, full_matrices=False)
    keep = s > s[0] * max(psi.shape) * np.finfo(float).eps
    u, s, vt = u[:, keep], s[keep], vt[keep]
    c = vt.T @ ((u.T @ y) / s)
    h = np.einsum("ij,ij->i", u, u)
    with np.errstate(divide="ignore", invalid="ignore"):
        loo = (y - psi @ c) / (1.0 - h)
    loo_error = float(np.mean(loo**2) / np.var(y)) if np.all(h < 1.0 - 1e-12) else math.inf
    return c, loo_error


def _named(label: str, values: Any, n: int) -> dict[str, np.ndarray]:
    """The outputs as {name: float array (n,)}; a bare array is the output "y"."""
    if not isinstance(values, Mapping):
        values = {"y": values}
    if not values:
        raise ValueError(f"{label}: got an empty mapping, expected name -> values")
    out = {}
    for name, v in values.items():
        try:
            y = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{label}[{name!r}]: got {v!r}, expected real numbers") from None
        if y.shape != (n,):
            raise ValueError(f"{label}[{name!r}]: got shape {y.shape}, expected ({n},)")
        out[str(name)] = y
    return out


def pce_indices(
    laws: Mapping[str, Any],
    order: int,
    *,
    model: Callable[[np.ndarray], Any] | None = None,
    samples: int | None = None,
    seed: int = 0,
    unit: np.ndarray | None = None,
    outputs: Mapping[str, Any] | np.ndarray | None = None,
    germ: str = "law",
) -> PCEResult:
    """First and total Sobol' indices of a polynomial chaos fitted by least squares.

    Either ``model`` (run here on ``samples`` scrambled Sobol' points) or ``unit`` and
    ``outputs`` (evaluations already made, e.g. on a :class:`~drillopt.uq.sobol.SobolDesign`;
    see :func:`pce_from_design`). The germs and the estimators are in the module's docstring.

    Parameters
    ----------
    laws : mapping of str to law
        Parameter name -> law (``drillopt.uq.maxent_law``), the columns in this order.
    order : int
        Total degree of the expansion, >= 1.
    model : callable, optional
        ``model(points)`` with points (n, D) in physical values (``map_unit(laws, unit)``)
        returns a mapping of output name -> (n,) values, or one (n,) array (the output "y").
    samples : int, optional
        Points for ``model``; default the smallest power of two >= 2 x the number of terms.
    seed : int
        >= 0, seeds the scrambling of the points for ``model``.
    unit : array (n, D), optional
        Points in [0, 1]^D; the model was run at ``map_unit(laws, unit)``.
    outputs : mapping of str to array (n,), or array (n,), optional
        The model's values there.
    germ : {"law", "uniform"}
        ``"law"``: polynomials orthonormal under each input's own law; ``"uniform"``: shifted
        Legendre polynomials of U_j = F_j(X_j).

    Returns
    -------
    PCEResult
        Non-finite evaluations are left out of an output's fit (``dropped``).

    Raises
    ------
    ValueError
        Naming the field and the value: a bad order, samples, seed or germ, both or neither of
        ``model`` and ``unit``/``outputs``, outputs of the wrong shape, no more finite
        evaluations than terms, a constant output, a law chaospy cannot expand (germ "law").
    """
    start = time.perf_counter()
    names, dicts = check_laws(laws)
    if germ not in GERMS:
        raise ValueError(f"germ: got {germ!r}, expected one of {list(GERMS)}")
    if isinstance(order, bool) or not isinstance(order, numbers.Integral) or order < 1:
        raise ValueError(f"order: got {order!r}, expected an integer >= 1")
    if (model is None) == (unit is None and outputs is None):
        raise ValueError(
            f"model: got {'a model and points' if model is not None else 'neither'}, expected "
            "either model or unit and outputs"
        )
    laws = _germ_laws(laws, germ)
    expansion, alpha = _expansion(laws, int(order), germ)
    terms = len(alpha)
    if model is not None:
        if samples is None:
            samples = 1 << (2 * terms - 1).bit_length()
        if isinstance(samples, bool) or not isinstance(samples, numbers.Integral):
            raise ValueError(f"samples: got {samples!r}, expected an integer > {terms}")
        if samples <= terms:
            raise ValueError(
                f"samples: got {samples}, expected more than the {terms} terms of order {order}"
            )
        if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
            raise ValueError(f"seed: got {seed!r}, expected an integer >= 0")
        from scipy.stats import qmc

        with warnings.catch_warnings():  # the balance warning of a non-power of two
            warnings.simplefilter("ignore", UserWarning)
            u = qmc.Sobol(len(names), scramble=True, seed=int(seed)).random(int(samples))
        ys = _named("outputs", model(map_unit(laws, u)), len(u))
        used_seed: int | None = int(seed)
    else:
        if unit is None or outputs is None:
            raise ValueError(
                f"{'unit' if unit is None else 'outputs'}: got None, expected both unit and outputs"
            )
        u = np.asarray(unit, dtype=float)
        ys = _named("outputs", outputs, len(u))
        used_seed = None
    psi = np.asarray(expansion(*_germ_values(laws, u, germ).T), dtype=float).T
    result, loo, mean, var, dropped, coefs = {}, {}, {}, {}, {}, {}
    nonconstant = alpha.sum(axis=1) > 0
    for name, y in ys.items():
        ok = np.isfinite(y)
        if ok.sum() <= terms:
            raise ValueError(
                f"outputs[{name!r}]: got {int(ok.sum())} finite evaluations, expected more than "
                f"the {terms} terms of order {order}"
            )
        if np.ptp(y[ok]) == 0.0:
            raise ValueError(f"outputs[{name!r}]: got a constant output, expected a varying one")
        c, loo[name] = _fit(psi[ok], y[ok])
        c2 = c**2
        v = float(c2[nonconstant].sum())
        result[name] = {}
        for j, p in enumerate(names):
            has_j = alpha[:, j] > 0
            only_j = has_j & (alpha.sum(axis=1) == alpha[:, j])
            result[name][p] = {
                "first": float(c2[only_j].sum() / v),
                "total": float(c2[has_j].sum() / v),
            }
        mean[name] = float(c[~nonconstant].sum())
        var[name] = v
        dropped[name] = int((~ok).sum())
        coefs[name] = [float(x) for x in c]
    return PCEResult(
        names=names,
        outputs=result,
        order=int(order),
        terms=terms,
        samples=len(u),
        seed=used_seed,
        loo_error=loo,
        mean=mean,
        variance=var,
        dropped=dropped,
        multi_indices=alpha.tolist(),
        coefficients=coefs,
        wall_time_s=time.perf_counter() - start,
        laws=dicts,
        germ=germ,
    )


def pce_from_design(
    design: SobolDesign, outputs: Mapping[str, Any], order: int, germ: str = "law"
) -> PCEResult:
    """:func:`pce_indices` fitted on the evaluations of a Sobol' design (no new model runs).

    Parameters
    ----------
    design : SobolDesign
        The design the model was run on.
    outputs : mapping of str to array (N (D + 2),)
        As for :func:`~drillopt.uq.sobol.sobol_indices`; non-finite values are left out.
    order : int
        Total degree, >= 1.
    germ : {"law", "uniform"}
        As for :func:`pce_indices`.

    Returns
    -------
    PCEResult
    """
    if not isinstance(design, SobolDesign):
        raise ValueError(f"design: got {type(design).__name__}, expected a SobolDesign")
    return pce_indices(design.law_objects(), order, unit=design.unit, outputs=outputs, germ=germ)
