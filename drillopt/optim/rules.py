"""Scenario rules of the expectation over W_0, with their derivatives w.r.t. the bit force.

The Beta law of W_0 (docs/model.md section 8) has its mean at w_0 = w_2 - f_c, so choosing the bit
force moves the scenarios: the deviations dW_k = W_k - w_0 and, for the Gauss rule, the weights
depend on f_c through alpha(w_0), beta(w_0) (and sigma = delta w_0 when the study gives delta).
Both rules return the derivatives d dW_k / d f_c and d w_k / d f_c (docs/optimization.md
"Expectation over W_0"):

- :func:`gauss_scenarios`: the n-point Gauss-Jacobi rule (nodes z_k of the standardised variable,
  eigenvalues of the closed-form Jacobi matrix J(alpha, beta) of
  :meth:`drillopt.uq.laws.HookLoadBeta.gauss_nodes`; dW_k = sigma z_k). The derivatives are
  exact: dJ/df_c by CasADi's algorithmic differentiation of the closed-form entries, then first-
  order perturbation of the symmetric eigenproblem, dz_k = v_k^T dJ v_k and
  dv_k = sum_{j != k} (v_j^T dJ v_k) / (z_k - z_j) v_j, weights w_k = v_k[0]^2.
- :func:`sample_scenarios`: the sample average with common random numbers: fixed uniforms u_k
  from the study seed, x_k = I^-1(u_k; alpha, beta) (the regularised incomplete beta function),
  W_k = w_1 + (w_2 - w_1) x_k, weights 1/N. dx_k/df_c by implicit differentiation of
  I(x_k; alpha, beta) = u_k: dx = -(I_alpha d alpha + I_beta d beta) / f(x_k), with
  I_alpha = int_0^x (ln t - psi(alpha) + psi(alpha + beta)) f(t) dt and
  I_beta = int_0^x (ln(1 - t) - psi(beta) + psi(alpha + beta)) f(t) dt (f the Beta density;
  the centred scores avoid a cancellation), by adaptive quadrature over the support of f.

Other uncertain inputs of the study (``Study.inputs``, :mod:`drillopt.uq.inputs`) are scenario
variables beside W_0 (:func:`with_inputs`). Their laws do not depend on the decisions, so their
values are fixed per scenario and only W_0's part of the rule moves with f_c:

- "sample": scenario k also takes x_kj = F_j^-1(u_kj), the uniforms u_kj common random numbers
  from ``SeedSequence(seed, spawn_key=(input's key,))`` (:func:`input_uniforms`);
- "gauss": the tensor rule of W_0's n nodes and each input's n-point Gauss rule (its law's
  ``gauss(n)``), n^(1 + m) scenarios of weights w_i prod w_j, for m <= :data:`MAX_GAUSS_INPUTS`
  smooth inputs; d w / d f_c and d dW / d f_c are W_0's, times the inputs' weights.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy import integrate, special
from scipy.linalg import eigh_tridiagonal

# docs/model.md section 8: alpha, beta of (w1, w2, w0, sigma); arithmetic only, so it also builds
# the CasADi expressions differentiated here
from drillopt.uq.laws import alpha_beta_expressions


@dataclass
class ScenarioSet:
    """Scenarios of one bit force (plain data, SI).

    Attributes
    ----------
    bit_force : float
        f_c (N).
    w0 : float
        Mean hook load w_2 - f_c (N).
    deviations, weights : numpy.ndarray
        dW_k = W_k - w_0 (N) and the weights (sum 1).
    d_deviations, d_weights : numpy.ndarray
        Their derivatives w.r.t. f_c (per N).
    values : numpy.ndarray
        (K, m) values of the study's other uncertain inputs in each scenario (SI; m = 0
        without them).
    """

    bit_force: float
    w0: float
    deviations: np.ndarray
    weights: np.ndarray
    d_deviations: np.ndarray
    d_weights: np.ndarray
    values: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 0)))

    def __post_init__(self) -> None:
        if self.values.size == 0 and self.values.shape[0] != self.weights.size:
            self.values = np.zeros((self.weights.size, 0))

    @property
    def hook_loads(self) -> np.ndarray:
        return self.w0 + self.deviations


def _jacobi_entries(alpha, beta, n: int):
    """Diagonal and off-diagonal of the Jacobi matrix of the standardised Beta variable
    (the closed form behind :meth:`drillopt.uq.laws.HookLoadBeta.gauss_nodes`)."""
    c = alpha + beta
    diag = []
    for k in range(n):
        diag.append(
            -2.0
            * k
            * (alpha - beta)
            * (c + k - 1.0)
            * ca.sqrt(c + 1.0)
            / ((c + 2.0 * k) * (c + 2.0 * k - 2.0) * ca.sqrt(alpha * beta))
        )
    off = []
    for j in range(1, n):
        off2 = (
            j
            * ((alpha + j - 1.0) / alpha)
            * ((beta + j - 1.0) / beta)
            * (c / (c + 2.0 * j - 2.0)) ** 2
            * ((c + 1.0) / (c + 2.0 * j - 3.0))
            * ((c + j - 2.0) / (c + 2.0 * j - 1.0))
        )
        off.append(ca.sqrt(off2))
    return diag, off


@functools.cache
def _gauss_entry_function(w1: float, w2: float, n: int, delta: bool) -> ca.Function:
    """(f_c, s) -> (diag, off, sigma) and their derivatives w.r.t. f_c; s is sigma or delta."""
    fc = ca.SX.sym("f_c")
    s = ca.SX.sym("s")
    w0 = w2 - fc
    sigma = s * w0 if delta else s
    alpha, beta = alpha_beta_expressions(w1, w2, w0, sigma)
    diag, off = _jacobi_entries(alpha, beta, n)
    d = ca.vertcat(*diag)
    o = ca.vertcat(*off) if off else ca.SX(0, 1)
    return ca.Function(
        "gauss_entries",
        [fc, s],
        [
            d,
            o,
            sigma,
            ca.jacobian(d, fc),
            ca.jacobian(o, fc) if off else ca.SX(0, 1),
            ca.jacobian(sigma, fc),
        ],
    )


def gauss_scenarios(
    w1: float,
    w2: float,
    bit_force: float,
    n: int,
    sigma: float | None = None,
    delta: float | None = None,
) -> ScenarioSet:
    """The n-point Gauss-Jacobi rule of W_0 at ``bit_force`` and its derivatives (module doc).

    Exactly one of ``sigma`` (N) and ``delta`` (sigma = delta w_0) is given.
    """
    if (sigma is None) == (delta is None):
        raise ValueError("sigma, delta: got both or neither, expected exactly one")
    fun = _gauss_entry_function(w1, w2, int(n), delta is not None)
    s = sigma if sigma is not None else delta
    d, o, sig, dd, do, dsig = (np.array(v, float).ravel() for v in fun(bit_force, s))
    sig, dsig = float(sig[0]), float(dsig[0])
    w0 = w2 - bit_force
    if n == 1:
        z, vec = d.copy(), np.ones((1, 1))
    else:
        z, vec = eigh_tridiagonal(d, o)
    # dJ as a dense symmetric matrix (small: n <= a few tens)
    dJ = np.diag(dd)
    if n > 1:
        dJ += np.diag(do, 1) + np.diag(do, -1)
    A = vec.T @ dJ @ vec  # A[j, k] = v_j^T dJ v_k
    dz = np.diag(A).copy()
    w = vec[0, :] ** 2
    dw = np.zeros(n)
    for k in range(n):
        dv0 = 0.0
        for j in range(n):
            if j != k:
                dv0 += A[j, k] / (z[k] - z[j]) * vec[0, j]
        dw[k] = 2.0 * vec[0, k] * dv0
    total = w.sum()
    weights = w / total
    d_weights = dw / total - w * dw.sum() / total**2
    return ScenarioSet(
        bit_force=float(bit_force),
        w0=float(w0),
        deviations=sig * z,
        weights=weights,
        d_deviations=dsig * z + sig * dz,
        d_weights=d_weights,
    )


def common_uniforms(seed: int, n: int) -> np.ndarray:
    """The fixed uniforms u_k of the sample-average rule: draw k from SeedSequence(seed, (k,))."""
    return np.array(
        [
            np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,))).random()
            for k in range(n)
        ]
    )


def _dI(x: float, a: float, b: float) -> tuple[float, float, float]:
    """I(x; a, b), dI/da, dI/db of the regularised incomplete beta function.

    dI/da = int_0^x (ln t - psi(a) + psi(a + b)) f(t) dt, dI/db likewise with ln(1 - t) and
    psi(b): the scores are centred inside the integral (their mean under f is zero), which is
    the same in exact arithmetic as int ln t f - I (psi(a) - psi(a + b)) but does not subtract
    two terms hundreds of times larger than the result (alpha ~ 1e4 for sigma = 1 kN).
    """
    lb = special.betaln(a, b)
    psi_ab = special.digamma(a + b)
    ca_, cb_ = special.digamma(a) - psi_ab, special.digamma(b) - psi_ab

    def f(t):
        return np.exp((a - 1.0) * np.log(t) + (b - 1.0) * np.log1p(-t) - lb)

    m = (a - 1.0) / (a + b - 2.0)  # mode
    s = np.sqrt(a * b / ((a + b) ** 2 * (a + b + 1.0)))
    lo = max(0.0, m - 60.0 * s)
    hi = x
    opts = {"epsabs": 0.0, "epsrel": 1e-13, "limit": 200}
    if hi <= lo:
        ia = ib = 0.0
    else:
        pts = [p for p in (m - 5 * s, m, m + 5 * s) if lo < p < hi]
        ia = integrate.quad(lambda t: (np.log(t) - ca_) * f(t), lo, hi, points=pts or None, **opts)[
            0
        ]
        ib = integrate.quad(
            lambda t: (np.log1p(-t) - cb_) * f(t), lo, hi, points=pts or None, **opts
        )[0]
    return float(special.betainc(a, b, x)), float(ia), float(ib)


def sample_scenarios(
    w1: float,
    w2: float,
    bit_force: float,
    uniforms: np.ndarray,
    sigma: float | None = None,
    delta: float | None = None,
) -> ScenarioSet:
    """The sample-average rule with common random numbers ``uniforms`` (module doc)."""
    if (sigma is None) == (delta is None):
        raise ValueError("sigma, delta: got both or neither, expected exactly one")
    fc = ca.SX.sym("f_c")
    w0s = w2 - fc
    sig_s = sigma if sigma is not None else delta * w0s
    a_s, b_s = alpha_beta_expressions(w1, w2, w0s, sig_s)
    ab = ca.Function("ab", [fc], [a_s, b_s, ca.jacobian(a_s, fc), ca.jacobian(b_s, fc)])
    a, b, da, db = (float(v) for v in ab(bit_force))
    u = np.asarray(uniforms, float)
    x = special.betaincinv(a, b, u)
    span = w2 - w1
    w0 = w2 - bit_force
    dev = w1 + span * x - w0
    lb = special.betaln(a, b)
    ddev = np.empty_like(x)
    for k, xk in enumerate(x):
        _, Ia, Ib = _dI(float(xk), a, b)
        pdf = np.exp((a - 1.0) * np.log(xk) + (b - 1.0) * np.log1p(-xk) - lb)
        dx = -(Ia * da + Ib * db) / pdf
        ddev[k] = span * dx + 1.0  # d(w1 + span x - (w2 - f_c)) / d f_c
    n = u.size
    return ScenarioSet(
        bit_force=float(bit_force),
        w0=float(w0),
        deviations=dev,
        weights=np.full(n, 1.0 / n),
        d_deviations=ddev,
        d_weights=np.zeros(n),
    )


#: the most other uncertain inputs of a Gauss tensor rule
MAX_GAUSS_INPUTS = 3


def input_uniforms(seed: int, n: int, key: int) -> np.ndarray:
    """The n common uniforms of an input (``UncertainInput.spawn_key()``), apart from W_0's."""
    rng = np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(int(key),)))
    return rng.random(n)


def with_inputs(base: ScenarioSet, inputs: Sequence, rule: str, n: int, seed: int) -> ScenarioSet:
    """W_0's scenarios ``base`` with the other uncertain inputs added (module docstring)."""
    if not inputs:
        return base
    if rule == "sample":
        cols = [
            np.asarray(u.law.quantile(input_uniforms(seed, n, u.spawn_key())), float)
            for u in inputs
        ]
        return dataclasses.replace(base, values=np.column_stack(cols))
    if len(inputs) > MAX_GAUSS_INPUTS:
        raise ValueError(
            f"inputs: got {len(inputs)} for a Gauss tensor rule, expected at most "
            f"{MAX_GAUSS_INPUTS} (use the 'sample' rule)"
        )
    rules = [u.law.gauss(n) for u in inputs]  # (nodes, weights) of each input
    grids = np.meshgrid(np.arange(base.weights.size), *[np.arange(n)] * len(inputs), indexing="ij")
    idx = [g.ravel() for g in grids]
    w_in = np.prod([rules[j][1][idx[j + 1]] for j in range(len(inputs))], axis=0)
    i0 = idx[0]
    return ScenarioSet(
        base.bit_force,
        base.w0,
        base.deviations[i0],
        base.weights[i0] * w_in,
        base.d_deviations[i0],
        base.d_weights[i0] * w_in,
        np.column_stack([rules[j][0][idx[j + 1]] for j in range(len(inputs))]),
    )


def scenario_rule(study) -> Callable[[float], ScenarioSet]:
    """f_c -> ScenarioSet for a :class:`drillopt.optim.study.Study` (its rule, n, seed, sigma,
    and its other uncertain inputs: :func:`with_inputs`)."""
    case = study.case
    w1, w2 = case.hook_load.minimum, case.hook_load.maximum
    unc = study.uncertainty
    rule = study.scenarios
    inputs = tuple(getattr(study, "inputs", ()))
    if rule.rule == "gauss":
        return lambda fc: with_inputs(
            gauss_scenarios(w1, w2, fc, rule.n, unc.sigma, unc.delta), inputs, "gauss", rule.n, 0
        )
    u = common_uniforms(rule.seed, rule.n)
    return lambda fc: with_inputs(
        sample_scenarios(w1, w2, fc, u, unc.sigma, unc.delta), inputs, "sample", rule.n, rule.seed
    )


def nominal_scenarios(bit_force: float, w2: float) -> ScenarioSet:
    """The nominal problem: one scenario at W_0 = w_0 exactly."""
    return ScenarioSet(
        float(bit_force),
        float(w2 - bit_force),
        np.zeros(1),
        np.ones(1),
        np.zeros(1),
        np.zeros(1),
    )


__all__ = [
    "MAX_GAUSS_INPUTS",
    "ScenarioSet",
    "common_uniforms",
    "input_uniforms",
    "gauss_scenarios",
    "nominal_scenarios",
    "sample_scenarios",
    "scenario_rule",
    "with_inputs",
]
