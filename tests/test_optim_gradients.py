"""Derivatives of the robust setpoint problem against finite differences (docs/optimization.md).

1. The AD Jacobian of the smooth per-scenario quantities (``rop``, ``severity_smooth``,
   ``wob_max_smooth``) of :func:`drillopt.optim.quantities.quantity_function` w.r.t.
   p = (f_c, U_in, Omega, dW), at a setpoint where stick-slip develops (100 kN, 100 rpm) and a
   smooth one (90 kN, 180 rpm).
2. The scenario rules' derivatives w.r.t. the bit force (Gauss-Jacobi and sample average with
   common random numbers; sigma and delta given), and the rules against
   :class:`drillopt.uq.laws.HookLoadBeta`.
3. The chain rule of :class:`drillopt.optim.problem.ScenarioEvaluator` through the Beta
   scenarios (robust Gauss, sample rule, nominal), the weights' gradients, the arrays of every
   registered limit kind (:mod:`drillopt.optim.limits`) and the gradients of
   :class:`drillopt.optim.formulation.Formulation` (objective with a risk weight, and the rows
   of every pair of limit kind and risk measure of :mod:`drillopt.optim.risk`).
4. :class:`drillopt.reduced.critical.CriticalBitForce` against exact eigen-solves, and its
   derivative.
5. The smooth max/min are upper bounds of the exact ones, by at most tau log N.

Finite-difference error study (the approach of tests/test_dynamics_consistency.py). Central
differences at relative steps r = 1, 10^-0.5, .., 1e-7 (half decades) of a scale per variable;
the actual step is (x + h) - (x - h) in floating point. Model of the error (relative to
max |dq/dx|): truncation c_t r^2 plus round-off c_n / r.

- c_n = 3 sqrt(2) sigma / (2 scale max |dq/dx|): three standard deviations of (e+ - e-) / (2 h)
  for the round-off e of the function, whose standard deviation sigma is measured apart, by
  the ECnoise estimate (More and Wild, SIAM J. Sci. Comput. 33 (2011) 1292): the k-th
  differences (k = 3 .. 6) of 9 values at spacings of 1e-6 scale, sigma^2 = (k!)^2 / (2k)!
  mean((Delta^k f)^2), the largest of the four orders, and at least half an ulp of f (ECnoise
  gives 0 where the samples are exactly linear at its spacing). (The spread of f over
  perturbations of a few ulps, which tests/test_dynamics_consistency.py uses, underestimates
  it here by factors
  of 5 to 70: at ulp distances the round-off of neighbouring evaluations is still correlated; at
  1e-6 of the scale it is not, and the truncation in the differences, of order
  f^(k) (1e-6 scale)^k, is far below the round-off.)
- c_t = error / r^2 at the smallest step where truncation still dominates (error > 10 c_n / r,
  on the way down to the smallest error);
  the two smallest such steps must follow the h^2 law (a factor 5 .. 20 per half decade), so
  that c_t is the truncation constant, not an accident. The largest steps may lie outside the
  asymptotic regime (a chance row's logistic, of width 0.02 max, is crossed by a 10 kN step):
  there the error need only decrease. Where no step is truncation-dominated (the flow
  derivatives of the dynamics), c_t is the largest step's error, an upper bound.
- Every asymptotic step's error down to the balanced step is within MODEL_FACTOR = 3 times the
  model (measured: at most 1.73), the smaller steps within ROUNDOFF_FACTOR = 10 (round-off
  samples; measured up to 5.2 on other NumPy/SciPy builds); the model at its minimum (the
  balanced step) is below a stated
  resolution, so that an AD error above the resolution would show as a floor above the model;
  and the error rises again at the smallest steps (the round-off regime, the V of the study).

Runs are short (4 s with the window [2, 4] s, steady start, dt = 2 ms: 1001 samples) so that the
file stays fast; the compiled quantity Function and its Jacobian (about 25 s to compile) are
shared by every test through the module's code cache (the same generated code).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - python 3.10
    import tomli as tomllib

from drillopt.dynamics.compile import compiled
from drillopt.dynamics.newmark import build_functions
from drillopt.dynamics.system import (
    N_PARAMETERS,
    DynamicsOptions,
    case_model_values,
    reduced_system,
)
from drillopt.fe.fluid import fluid_state
from drillopt.io.casefile import load_case
from drillopt.optim.formulation import Formulation
from drillopt.optim.lateralq import LATERAL_QUANTITIES
from drillopt.optim.limits import LIMIT_KINDS, TAU_POWER, TAU_TORQUE
from drillopt.optim.problem import (
    ScenarioEvaluator,
    study_critical_bit_force,
    study_model,
)
from drillopt.optim.quantities import (
    QUANTITIES,
    SMOOTH,
    Window,
    quantity_function,
    sensitivity_function,
)
from drillopt.optim.risk import RISK_MEASURES
from drillopt.optim.rules import common_uniforms, gauss_scenarios, sample_scenarios
from drillopt.optim.study import Limit
from drillopt.optim.studyfile import load_study
from drillopt.reduced.critical import CRITICAL_FLOW_MARGIN, CriticalBitForce
from drillopt.reduced.model import build_model
from drillopt.reduced.prestress import critical_bit_force
from drillopt.uq.laws import HookLoadBeta

EPS = np.finfo(float).eps
RPM = 2.0 * math.pi / 60.0
STUDY_FILE = Path(__file__).resolve().parents[1] / "studies" / "robust_vs_nominal.toml"
W1, W2 = 408e3, 1078e3  # hook-load support of the seed case (N)

#: the short run of every scenario in this file: [0, T_END] from the steady start, window
#: [T_A, T_END]; the temperatures are the shipped study's smoothing
T_END, T_A = 4.0, 2.0
TAU_W, TAU_F = 0.1, 100.0

#: relative FD steps, by half decades (the h^2 law is a factor 10 per step)
STEPS = 10.0 ** -np.arange(0.0, 7.01, 0.5)
#: spacing of the ECnoise values, relative to the scale
NOISE_SPACING = 1e-6
#: three standard deviations of (e+ - e-) / (2 h) for iid round-off e of standard deviation
#: sigma: 3 sqrt(2) sigma / (2 h)
NOISE_FACTOR = 3.0 * math.sqrt(2.0) / 2.0
#: tolerance of every asymptotic step's error against the model (a single sample of the
#: round-off may exceed three standard deviations; measured at most 1.73 where tests pass)
MODEL_FACTOR = 3.0
#: the same on the round-off side of the balanced step: there each error is one sample of the
#: round-off of two evaluations, and the round-off of this model is not white (the correction
#: iterations stop at a relative tolerance, and neighbouring points share iterates); measured
#: up to 5.2 times the ECnoise model with NumPy 2.4 / SciPy 1.17 (at most 1.73 with the builds
#: the study was first made with), so the bound there is an order of magnitude, the V's shape
ROUNDOFF_FACTOR = 10.0


# ------------------------------------------------------------------------------------------------
# The finite-difference study
# ------------------------------------------------------------------------------------------------


def ecnoise(values: np.ndarray) -> np.ndarray:
    """Round-off standard deviation of each column of ``values`` (9 equally spaced samples)."""
    out = []
    for k in (3, 4, 5, 6):
        d = np.diff(values, n=k, axis=0)
        gamma = math.factorial(k) ** 2 / math.factorial(2 * k)
        out.append(np.sqrt(gamma * np.mean(d**2, axis=0)))
    return np.max(out, axis=0)


@dataclasses.dataclass
class Sweep:
    """Central differences of every output of f along one variable, and its round-off noise."""

    scale: float
    fd: dict[str, np.ndarray]  # name -> (len(STEPS), m)
    sigma: dict[str, np.ndarray]  # name -> (m,)


def sweep(f, x0, j: int, scale: float) -> Sweep:
    """FD of f (x -> dict of arrays) along x_j at every step of STEPS, and the ECnoise."""
    x0 = np.asarray(x0, float)
    fd: dict[str, list] = {}
    for r in STEPS:
        xp, xm = x0.copy(), x0.copy()
        xp[j] += r * scale
        xm[j] -= r * scale
        fp, fm = f(xp), f(xm)
        for name in fp:
            d = (np.asarray(fp[name], float) - np.asarray(fm[name], float)) / (xp[j] - xm[j])
            fd.setdefault(name, []).append(np.ravel(d))
    samples = []
    for k in range(-4, 5):
        x = x0.copy()
        x[j] += k * NOISE_SPACING * scale
        samples.append(f(x))
    sigma = {}
    for name in samples[0]:
        vals = np.array([np.ravel(np.asarray(s[name], float)) for s in samples])
        # no value is computed better than to half an ulp: ECnoise gives 0 where the samples
        # are exactly linear (or equal) at its spacing, which the FD's round-off is not
        sigma[name] = np.maximum(ecnoise(vals), 0.5 * np.spacing(np.abs(vals).max(axis=0)))
    return Sweep(scale, {k: np.array(v) for k, v in fd.items()}, sigma)


@dataclasses.dataclass
class StepStudy:
    """Error of the FD against the exact derivative (relative to its largest entry), per step."""

    name: str
    err: np.ndarray
    model: np.ndarray
    c_t: float
    c_n: float
    i_t: int  # the smallest truncation-dominated step (0 if none)
    truncation_seen: bool

    @property
    def i_star(self) -> int:
        return int(np.argmin(self.model))

    def table(self) -> str:
        e = " ".join(f"{x:.1e}" for x in self.err)
        m = " ".join(f"{x:.1e}" for x in self.model)
        i = self.i_star
        return (
            f"{self.name}: error {e}; model {m}; best {self.err.min():.1e} at r = "
            f"{STEPS[int(np.argmin(self.err))]:.0e}; at the balanced step r* = {STEPS[i]:.0e}: "
            f"error {self.err[i]:.1e}, model {self.model[i]:.1e}"
        )


def analyse(sw: Sweep, name: str, exact, label: str = "") -> StepStudy:
    """The error of the FD at every step and its model c_t r^2 + c_n / r (module docstring)."""
    exact = np.ravel(np.asarray(exact, float))
    s = np.abs(exact).max()
    assert s > 0, f"{label or name}: zero derivative, use assert_zero_derivative"
    err = np.abs(sw.fd[name] - exact[None, :]).max(axis=1) / s
    c_n = NOISE_FACTOR * float(sw.sigma[name].max()) / (sw.scale * s)
    # truncation dominates only on the way down to the smallest error: past it the error rises
    # with the round-off, which may exceed a 10 c_n / r line when c_n underestimates it
    down = np.arange(STEPS.size) <= int(np.argmin(err))
    dominated = np.flatnonzero((err > 10 * c_n / STEPS) & down)
    i_t = int(dominated.max()) if dominated.size else 0
    c_t = float(err[i_t] / STEPS[i_t] ** 2)
    model = c_t * STEPS**2 + c_n / STEPS
    return StepStudy(label or name, err, model, c_t, c_n, i_t, bool(dominated.size))


def check(st: StepStudy, resolution: float) -> None:
    """The assertions of the error study (module docstring)."""
    info = st.table()
    i_t = st.i_t
    if st.truncation_seen and i_t > 0 and st.err[i_t - 1] > 10 * st.c_n / STEPS[i_t - 1]:
        # the two smallest truncation-dominated steps follow the h^2 law: a factor 10 per half
        # decade (so that c_t is the truncation constant, not an accident of one step)
        assert 5 < st.err[i_t - 1] / st.err[i_t] < 20, info
    # the asymptotic steps down to the balanced one (r_t >= r >= r*) are within the model; the
    # round-off side (r < r*) within ROUNDOFF_FACTOR of it; the larger steps only decrease
    i = st.i_star
    assert np.all(st.err[i_t : i + 1] <= MODEL_FACTOR * st.model[i_t : i + 1]), info
    assert np.all(st.err[i + 1 :] <= ROUNDOFF_FACTOR * st.model[i + 1 :]), info
    assert np.all(np.diff(st.err[: i_t + 1]) < 0), info
    assert st.model[st.i_star] < resolution, info
    # the round-off regime: the error grows again at small steps (the V of the study)
    assert st.err[-1] > 10 * st.err.min(), info


def assert_zero_derivative(sw: Sweep, name: str, exact, label: str) -> None:
    """A derivative that is exactly zero: every FD must be exactly zero as well."""
    assert np.all(np.asarray(exact) == 0), label
    assert np.all(sw.fd[name] == 0), f"{label}: FD {np.abs(sw.fd[name]).max():.1e}, expected 0"


# ------------------------------------------------------------------------------------------------
# Fixtures
# ------------------------------------------------------------------------------------------------


#: a private code-generation cache for this module (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("private_codegen_cache")


@pytest.fixture(scope="module")
def case():
    return load_case("ritto2009")


@pytest.fixture(scope="module")
def model(case):
    return build_model(case)


def short_options() -> DynamicsOptions:
    return DynamicsOptions(t_end=T_END, start="steady")


@pytest.fixture(scope="module")
def scenario(case, model):
    """The quantity Function of the short run, compiled, and its derivative dq/dp: the forward
    sensitivities along the four unit vectors, compiled (the optimiser's derivative; they equal
    the reverse-mode Jacobian to round-off, tests/test_sensitivity.py).

    The generated code of both is the one :meth:`ScenarioEvaluator.from_study` generates for
    the nominal short study (same options, window and temperatures; the sensitivities along
    its 3 decisions), so that the compiled libraries are shared with the nominal evaluator
    below: dq/dp comes from two calls of the 3-direction Function, seeds (f_c, U_in, Omega)
    and then dW (a direction's tangents do not depend on the other seeds).
    """
    opts = short_options()
    rs = reduced_system(case, model.reduced, opts)
    sym = build_functions(rs)
    window = Window(T_A, T_END, opts.dt)
    fun = quantity_function(rs, sym, window, TAU_W, TAU_F)
    sens = compiled(sensitivity_function(rs, sym, window, TAU_W, TAU_F, directions=3)).function
    unit = np.eye(N_PARAMETERS)

    def jac(p):
        """(q, dq/dp (len(QUANTITIES) x 4)) at p = (f_c, U_in, Omega, dW)."""
        q, d_z = sens(_pad(p), unit[:, :3])
        _, d_w = sens(_pad(p), unit[:, [3, 3, 3]])
        return q, np.hstack([np.array(d_z), np.array(d_w)[:, :1]])

    return SimpleNamespace(
        rs=rs,
        sym=sym,
        window=window,
        fun=_padded(compiled(fun).function),
        jac=jac,
    )


#: p's entries after (f_c, U_in, Omega, dW): an ideal top drive's gains (unused) and the seed
#: case's model parameters
TAIL = np.array([0.0, 0.0, *case_model_values(load_case("ritto2009"))])


def _pad(p) -> np.ndarray:
    p = np.asarray(p, float)
    return p if p.size == N_PARAMETERS else np.concatenate([p, TAIL[p.size - 4 :]])


def _padded(fun):
    """The quantity Function called with p = (f_c, U_in, Omega, dW): the top drive's gains (an
    ideal one's, unused) and the case's model parameters appended."""
    return lambda p: fun(_pad(p))


def quantities(fun, p) -> dict[str, float]:
    p = _pad(p)
    q = np.array(fun(p)).ravel()
    return dict(zip(QUANTITIES, q, strict=True))


# ------------------------------------------------------------------------------------------------
# 1. The per-scenario quantities: AD against FD
# ------------------------------------------------------------------------------------------------

#: p = (f_c, U_in, Omega, dW); dW < 0 is a hook load below its mean: more bit force
SETPOINTS = {
    "stick_slip_100kN_100rpm": np.array([100e3, 1.5, 100 * RPM, 0.0]),
    "smooth_90kN_180rpm": np.array([90e3, 1.5, 180 * RPM, -2e3]),
}
#: FD scales of p: 2 kN keeps the bit force f_c - dW below f_c,cr = 103.2 kN (U_in = 1.5 m/s)
#: at the 100 kN setpoint (the reduced model is not valid for a buckled string); 1 m/s spans
#: U_in in [0.5, 2.5] m/s at the largest step; 1 rad/s is 10 % of Omega at 100 rpm
P_SCALE = (2e3, 1.0, 1.0, 2e3)
PARAMETER_IDS = ("bit_force", "inlet_velocity", "rotary_speed", "hook_deviation")
#: resolution of the comparison (the model's minimum must be below it). The flow moves the
#: quantities very little (d ln q / d ln U_in ~ 1e-8 for rop, 1e-6 for the smooth severity),
#: so that the round-off of q limits the FD to ~1e-6 of dq/dU_in even at a 1 m/s step, and its
#: truncation is never seen; the other parameters are resolved to ~1e-10 .. 5e-8.
P_RESOLUTION = (1e-7, 1e-4, 1e-7, 1e-7)


@pytest.fixture(scope="module", params=list(SETPOINTS))
def quantity_study(request, scenario):
    """AD Jacobian of the smooth quantities at a setpoint and the FD sweeps of every p_j.

    Measured (error relative to |dq/dp_j|: best error, at the relative step r; steps of 2 kN,
    1 m/s, 1 rad/s, 2 kN times r):

        100 kN, 100 rpm   f_c              U_in             Omega            dW
        rop               3.0e-11 (3e-3)   6.9e-07 (1e-1)   2.6e-10 (1e-4)   4.7e-12 (3e-3)
        severity_smooth   2.6e-09 (3e-3)   1.3e-06 (3e-1)   2.8e-10 (1e-4)   2.8e-09 (3e-3)
        wob_max_smooth    1.7e-14 (3e-3)   6.8e-07 (3e-1)   6.5e-09 (3e-4)   8.2e-15 (1e-2)
        90 kN, 180 rpm, dW = -2 kN
        rop               4.7e-12 (3e-3)   6.0e-07 (1e+0)   5.5e-11 (1e-3)   3.9e-12 (1e-2)
        severity_smooth   2.3e-09 (3e-3)   5.2e-07 (1e+0)   3.8e-10 (3e-5)   9.9e-10 (3e-3)
        wob_max_smooth    3.6e-14 (3e-2)   9.7e-07 (1e+0)   1.1e-09 (3e-3)   1.7e-13 (3e-2)

    The model's minimum is at most 3.0e-8 for f_c, Omega and dW (P_RESOLUTION 1e-7) and
    2.1e-5 for U_in (1e-4); every error is within 1.2 times the model.
    """
    p0 = SETPOINTS[request.param]
    idx = [QUANTITIES.index(n) for n in SMOOTH]
    q0, dq = scenario.jac(p0)
    q0 = np.array(q0).ravel()
    dq = np.array(dq)

    def f(p):
        q = np.array(scenario.fun(p)).ravel()
        return {n: q[i : i + 1] for n, i in zip(SMOOTH, idx, strict=True)}

    sweeps = [sweep(f, p0, j, P_SCALE[j]) for j in range(4)]
    return SimpleNamespace(
        name=request.param,
        p0=p0,
        q0=dict(zip(QUANTITIES, q0, strict=True)),
        J={n: dq[i] for n, i in zip(SMOOTH, idx, strict=True)},
        sweeps=sweeps,
        value=np.array(scenario.fun(p0)).ravel(),
    )


def test_quantity_runs_are_valid(quantity_study):
    """The runs behind the FD converged, the Jacobian's values are the Function's, and the
    Jacobian of the smooth quantities is finite and non-trivial."""
    qs = quantity_study
    assert qs.q0["converged"] == 1.0
    np.testing.assert_array_equal(qs.value, np.array(list(qs.q0.values())))
    for n in SMOOTH:
        assert np.all(np.isfinite(qs.J[n])) and np.all(qs.J[n] != 0), n
    # the deviation enters as a hook load: the bit force is f_c - dW, so WOB moves as f_c - dW
    assert qs.J["wob_max_smooth"][0] == pytest.approx(-qs.J["wob_max_smooth"][3], rel=1e-4)
    assert qs.J["wob_max_smooth"][0] == pytest.approx(1.0, abs=2e-3)


def test_stick_slip_develops_at_the_slow_setpoint(scenario):
    """The two setpoints differ as intended: from the 1 % steady-start perturbation (exact
    severity 0.01 at t = 0) the slow one grows (measured 0.0143 over [2, 4] s), the fast one
    hardly (0.0106). Stick-slip itself takes > 10 s to develop from the steady start."""
    slow = quantities(scenario.fun, SETPOINTS["stick_slip_100kN_100rpm"])
    fast = quantities(scenario.fun, SETPOINTS["smooth_90kN_180rpm"])
    assert slow["severity"] > 1.2 * 0.01
    assert fast["severity"] < slow["severity"]


@pytest.mark.parametrize("quantity", SMOOTH)
@pytest.mark.parametrize("j", range(4), ids=PARAMETER_IDS)
def test_quantity_ad_matches_finite_differences(quantity_study, quantity, j):
    qs = quantity_study
    st = analyse(
        qs.sweeps[j], quantity, qs.J[quantity][j], f"{qs.name} d{quantity}/d{PARAMETER_IDS[j]}"
    )
    print(st.table())
    check(st, P_RESOLUTION[j])


# ------------------------------------------------------------------------------------------------
# 2. The scenario rules
# ------------------------------------------------------------------------------------------------

#: FD scale of the bit force for the rules (10 kN)
RULE_SCALE = 1e4
#: resolution of the rules' FD (measured model minima: Gauss 2.3e-10 .. 2.5e-9, sample rule
#: where it passes 1.2e-8)
RULE_RESOLUTION = 1e-7
#: the sample rule's: its deviations w_1 + span x_k - w_0 are differences of hook loads ~1e6 N
#: (round-off ~1e-10 N) while d dW_k/d f_c is only ~5e-5 at sigma = 1 kN, so that the FD
#: resolves it to 1.6e-7 .. 3.4e-7 there (measured with the centred-score quadrature of
#: rules._dI, which passes every case of the test)
SAMPLE_RESOLUTION = 1e-6
DISPERSIONS = {
    "sigma_5kN": {"sigma": 5e3},
    "sigma_1kN": {"sigma": 1e3},
    "delta_0.005": {"delta": 5e-3},
}


def _sigma(bit_force: float, disp: dict) -> float:
    return disp["sigma"] if "sigma" in disp else disp["delta"] * (W2 - bit_force)


@pytest.mark.parametrize("bit_force", [40e3, 80e3])
@pytest.mark.parametrize("disp", list(DISPERSIONS))
@pytest.mark.parametrize("n", [1, 3, 5])
def test_gauss_rule_is_the_hook_load_law_rule(n, disp, bit_force):
    """Nodes and weights of gauss_scenarios are HookLoadBeta.gauss_nodes (the same closed form,
    evaluated by CasADi and by NumPy: equal to a few ulps; measured equal), the weights sum to
    one and the rule has the law's mean and variance."""
    kw = DISPERSIONS[disp]
    sc = gauss_scenarios(W1, W2, bit_force, n, **kw)
    sigma = _sigma(bit_force, kw)
    law = HookLoadBeta(W1, W2, W2 - bit_force, sigma)
    nodes, weights = law.gauss_nodes(n)
    assert sc.w0 == W2 - bit_force
    np.testing.assert_allclose(sc.hook_loads, nodes, rtol=4 * EPS, atol=0)
    np.testing.assert_allclose(sc.weights, weights, rtol=0, atol=4 * EPS)
    assert sc.weights.sum() == pytest.approx(1.0, abs=4 * EPS)
    assert sc.weights @ sc.deviations == pytest.approx(0.0, abs=1e-9 * sigma)
    if n > 1:
        assert sc.weights @ sc.deviations**2 == pytest.approx(sigma**2, rel=1e-12)
    else:
        assert np.all(sc.deviations == 0) and np.all(sc.d_deviations == 0)
        assert np.all(sc.weights == 1) and np.all(sc.d_weights == 0)


def _rule_outputs(rule):
    def f(x):
        sc = rule(float(x[0]))
        return {"deviations": sc.deviations, "weights": sc.weights}

    return f


@pytest.mark.parametrize("bit_force", [40e3, 80e3])
@pytest.mark.parametrize("disp", list(DISPERSIONS))
@pytest.mark.parametrize("n", [3, 5])
def test_gauss_rule_derivatives(n, disp, bit_force):
    """d dW_k / d f_c and d w_k / d f_c of the Gauss rule (eigen-perturbation of the Jacobi
    matrix) against FD (steps of 10 kN times r). Measured best errors (deviations, weights),
    at r = 1e-4 .. 1e-5: 80 kN, sigma 5 kN: 2.2e-10, 2.9e-10 (n = 3), 3.2e-10, 3.9e-10 (n = 5);
    sigma 1 kN: 7.0e-10, 1.2e-9 and 1.4e-9, 1.1e-9; delta 0.005: 1.1e-10, 1.0e-10 and 8.6e-11,
    2.6e-10; at 40 kN 7.1e-11 .. 9.0e-10. n = 1 is exact (dW = 0, w = 1: the other test)."""
    kw = DISPERSIONS[disp]

    def rule(fc):
        return gauss_scenarios(W1, W2, fc, n, **kw)

    sc = rule(bit_force)
    sw = sweep(_rule_outputs(rule), [bit_force], 0, RULE_SCALE)
    for name, exact in (("deviations", sc.d_deviations), ("weights", sc.d_weights)):
        st = analyse(sw, name, exact, f"gauss n={n} {disp} f_c={bit_force:.0f} d{name}")
        print(st.table())
        check(st, RULE_RESOLUTION)
    assert sc.d_weights.sum() == pytest.approx(0.0, abs=1e-12 * np.abs(sc.d_weights).max())


#: The sample rule's d dW_k/d f_c once lost digits (two cancellations: I_alpha formed as
#: int ln t f - I (psi(a) - psi(a+b)), terms ~200 times the result, then span dx + 1 ~ 5e-5);
#: rules._dI now integrates the centred scores, and these cases check it (best errors
#: 1.8e-9 .. 1.6e-8 at 5 kN and delta, 4e-8 .. 1e-7 at 1 kN, the FD's resolution there).


@pytest.mark.parametrize(
    ("disp", "bit_force"),
    [
        ("sigma_5kN", 40e3),
        pytest.param("sigma_5kN", 80e3),
        pytest.param("sigma_1kN", 40e3),
        pytest.param("sigma_1kN", 80e3),
        ("delta_0.005", 40e3),
        pytest.param("delta_0.005", 80e3),
    ],
)
def test_sample_rule_derivatives(disp, bit_force):
    """d dW_k / d f_c of the sample rule (implicit differentiation of I(x_k; alpha, beta) =
    u_k with common random numbers) against FD, and its weights' derivative (0). Measured
    (best error; model minimum): 40 kN, sigma 5 kN 4.7e-9 (1.2e-8), delta 0.005 7.7e-9
    (1.2e-8). Before the centred-score quadrature (note above) these were above the model:
    80 kN, sigma 5 kN 1.3e-7 (4.0e-8), delta 0.005 a floor at 1.6e-8, sigma 1 kN 6.7e-5
    (40 kN) and 3.8e-4 (80 kN); with it every case is within the model."""
    kw = DISPERSIONS[disp]
    u = common_uniforms(1, 5)

    def rule(fc):
        return sample_scenarios(W1, W2, fc, u, **kw)

    sc = rule(bit_force)
    sw = sweep(_rule_outputs(rule), [bit_force], 0, RULE_SCALE)
    assert_zero_derivative(sw, "weights", sc.d_weights, f"sample {disp} weights")
    st = analyse(sw, "deviations", sc.d_deviations, f"sample {disp} f_c={bit_force:.0f}")
    print(st.table())
    check(st, SAMPLE_RESOLUTION)


@pytest.mark.parametrize("bit_force", [40e3, 80e3])
@pytest.mark.parametrize("disp", list(DISPERSIONS))
def test_sample_rule_is_the_hook_load_law(disp, bit_force):
    """The sample rule's hook loads are the Beta law's quantiles of the fixed uniforms,
    W_k = w_1 + (w_2 - w_1) F^-1(u_k; alpha, beta) (docs/optimization.md), its weights 1/N."""
    kw = DISPERSIONS[disp]
    u = common_uniforms(1, 5)
    sc = sample_scenarios(W1, W2, bit_force, u, **kw)
    law = HookLoadBeta(W1, W2, W2 - bit_force, _sigma(bit_force, kw))
    assert sc.w0 == W2 - bit_force
    np.testing.assert_allclose(sc.hook_loads, law.scipy.ppf(u), rtol=4 * EPS, atol=0)
    assert np.all(sc.weights == 1 / u.size) and np.all(sc.d_weights == 0)


def test_common_uniforms_are_fixed():
    """Common random numbers: the same draws for every bit force, and draw k does not depend
    on how many are drawn."""
    u5 = common_uniforms(1, 5)
    np.testing.assert_array_equal(common_uniforms(1, 3), u5[:3])
    assert np.all((u5 > 0) & (u5 < 1))
    assert not np.array_equal(common_uniforms(2, 5), u5)


# ------------------------------------------------------------------------------------------------
# 3. The evaluator's chain rule, the limits and the formulation
# ------------------------------------------------------------------------------------------------

#: FD scales of z = (f_c, U_in, Omega): the 10 kN step keeps every Gauss node (80 kN + 9.3 kN)
#: below f_c,cr
Z_SCALE = (1e4, 1.0, 1.0)
DECISION_IDS = ("bit_force", "inlet_velocity", "rotary_speed")
#: resolution per decision; for the flow, outputs that depend on it only through the dynamics
#: (rop, the smooth severity and WOB, the objective, the stick-slip rows) are resolved to
#: ~1e-5 (see P_RESOLUTION); the other ones are dominated by Q(U_in), f_c,cr(U_in), p(U_in)
Z_RESOLUTION = (1e-7, 1e-4, 1e-7)

#: the formulations whose gradients are checked: every form of limit and a risk weight
FORMULATIONS = {
    "study_cvar": dict(
        limits=(
            Limit("stick_slip", True, "cvar", 0.5, beta=0.9, smoothing=TAU_W),
            Limit("buckling", True, "cvar", 1.0, beta=0.9, smoothing=TAU_F),
            Limit("hole_cleaning", True, "expectation", 0.04),
        ),
        risk_weight=0.0,
    ),
    "risk_chance": dict(
        limits=(
            Limit("stick_slip", True, "expectation", 0.5, smoothing=TAU_W),
            # max 0.9: WOBmax / f_c,cr of the scenarios is 0.70 .. 0.87, inside the logistic's
            # active range (width 0.02 max)
            Limit("buckling", True, "chance", 0.9, eps=0.1, smoothing=TAU_F),
            Limit("hole_cleaning", True, "cvar", 0.04, beta=0.8),
            Limit("pump", True, "deterministic", 20e6),
        ),
        risk_weight=1.0,
    ),
}


@functools.cache
def short_study(rule: str, sigma: str | None = None):
    """The shipped study, shortened: 4 s runs with the window [2, 4] s and 3 scenarios. Loaded
    once per (rule, sigma) in the module (a Study is frozen; its loading builds the model and
    the critical-force fit, about 1.5 s)."""
    data = tomllib.loads(STUDY_FILE.read_text(encoding="utf-8"))
    data["simulation"].update(t_end=f"{T_END} s", window_start=f"{T_A} s")
    data["scenarios"].update(rule=rule, n=3)
    if sigma is not None:
        data["uncertainty"] = {"sigma": sigma}
    study = load_study(data)
    assert study.dynamics_options() == short_options()
    assert study.limit("stick_slip").smoothing == TAU_W
    assert study.limit("buckling").smoothing == TAU_F
    return study


def every_pair(ev) -> dict:
    """The pairs of limit and risk measure that FORMULATIONS leave out (stick-slip chance,
    buckling expectation, hole-cleaning chance), so that every pair of the registries is
    checked. The chance levels are the limits' weighted means at ``ev``, so that the
    scenarios lie inside the logistic's active range (width 0.02 max)."""
    ss = float(ev.weights @ ev.limit("stick_slip").value)
    hc = float(ev.weights @ ev.limit("hole_cleaning").value)
    return dict(
        limits=(
            Limit("stick_slip", True, "chance", ss, eps=0.3, smoothing=TAU_W),
            Limit("buckling", True, "expectation", 1.0, smoothing=TAU_F),
            Limit("hole_cleaning", True, "chance", hc, eps=0.3),
        ),
        risk_weight=0.0,
    )


def top_drive_pairs(ev) -> dict[str, dict]:
    """Three formulations that pair each of the top-drive torque, the top-drive power and the
    MSE limits with each risk measure once (a formulation holds a kind once). The chance levels
    are the limits' weighted means at ``ev`` (the scenarios inside the logistic's range)."""

    def mean(name):
        return float(ev.weights @ ev.limit(name).value)

    tq, pw, mse = "top_drive_torque", "top_drive_power", "mse"
    return {
        "top_drive_a": dict(
            limits=(
                Limit(tq, True, "cvar", 1.0, beta=0.9, smoothing=TAU_TORQUE),
                Limit(pw, True, "expectation", 1.0, smoothing=TAU_POWER),
                Limit(mse, True, "chance", mean(mse), eps=0.3),
            ),
            risk_weight=0.0,
        ),
        "top_drive_b": dict(
            limits=(
                Limit(tq, True, "chance", mean(tq), eps=0.3, smoothing=TAU_TORQUE),
                Limit(pw, True, "cvar", 1.0, beta=0.8, smoothing=TAU_POWER),
                Limit(mse, True, "expectation", 300e6),
            ),
            risk_weight=0.5,
        ),
        "top_drive_c": dict(
            limits=(
                Limit(tq, True, "expectation", 1.0, smoothing=TAU_TORQUE),
                Limit(pw, True, "chance", mean(pw), eps=0.3, smoothing=TAU_POWER),
                Limit(mse, True, "cvar", 300e6, beta=0.9),
            ),
            risk_weight=0.0,
        ),
    }


def interior_aux(form: Formulation, ev) -> np.ndarray:
    """Aux values with every u_k > 0: at aux_start (t = VaR, u_k = (g_k - t)+) the beta = 0.9
    CVaR of 3 scenarios has t = max g_k and u = 0, so the CVaR row would not depend on z at all
    and its gradient u . dw / ((1 - beta) max) would be checked only as 0 = 0."""
    aux = form.aux_start(ev)
    for term in form.terms:
        sl = term.aux
        if sl.stop == sl.start:
            continue
        g = ev.limit(term.kind).value
        t = g.min() - 0.5 * (g.max() - g.min()) - 0.01 * np.abs(g).max()
        aux[sl.start] = t
        aux[sl.start + 1 : sl.stop] = g - t
    assert form.n_aux == 0 or np.any(aux != form.aux_start(ev))
    return aux


#: the lateral limit kinds: the seed case has no lateral response, so their arrays and their
#: pairs with every risk measure are checked on the collar-eccentricity case, in
#: tests/test_optim_lateral.py (the same FD study, :func:`analyse` and :func:`check`)
#: and the fatigue limit, which has no derivative (the derivative-free solver's): its values
#: against simulate --stresses are in tests/test_optim_fatigue.py
LATERAL_KINDS = ("contact_force", "von_mises", "fatigue")


def _outputs(ev, forms: dict, aux: dict) -> dict[str, np.ndarray]:
    out = {n: ev.values[n] for n in SMOOTH}
    out["weights"] = ev.weights
    for name, kind in LIMIT_KINDS.items():
        if name in LATERAL_KINDS:
            continue
        out[f"limit:{name}"] = ev.limit(kind).value
    for label, form in forms.items():
        out[f"objective:{label}"] = np.array([form.objective(ev)[0]])
        for row in form.rows(ev, aux[label]):
            out[f"row:{label}:{row.name}"] = np.array([row.value])
    return out


def _gradients(ev, forms: dict, aux: dict) -> dict[str, np.ndarray]:
    out = {n: ev.gradients[n] for n in SMOOTH}
    out["weights"] = ev.weight_gradients()
    for name, kind in LIMIT_KINDS.items():
        if name in LATERAL_KINDS:
            continue
        out[f"limit:{name}"] = ev.limit(kind).gradient
    for label, form in forms.items():
        out[f"objective:{label}"] = form.objective(ev)[1][None, :]
        for row in form.rows(ev, aux[label]):
            out[f"row:{label}:{row.name}"] = row.grad_z[None, :]
    return out


#: the evaluators: the robust problem (Gauss, 3 nodes, sigma 5 kN as shipped), the sample rule
#: (3 draws) at sigma 1 kN, the seed's other value (where the sample rule's derivative defect
#: was far above the FD resolution before the fix noted above test_sample_rule_derivatives),
#: and the nominal problem
EVALUATORS = ("gauss", "sample", "nominal")


@pytest.fixture(scope="module", params=EVALUATORS)
def evaluator_study(request, scenario):
    """The evaluator of the short study at its start point z0 = (80 kN, 1.5 m/s, 120 rpm): the
    gradients of every output and the FD sweeps of every decision (aux fixed, interior_aux).
    """
    rule = "sample" if request.param == "sample" else "gauss"
    study = short_study(rule, sigma="1 kN" if rule == "sample" else None)
    ev = ScenarioEvaluator.from_study(study, nominal=request.param == "nominal")
    z0 = study.start_point()
    e0 = ev.evaluate(z0, derivatives=True)
    K = e0.weights.size
    forms = {k: Formulation(n_scenarios=K, **v) for k, v in FORMULATIONS.items()}
    forms["every_pair"] = Formulation(n_scenarios=K, **every_pair(e0))
    forms.update({k: Formulation(n_scenarios=K, **v) for k, v in top_drive_pairs(e0).items()})
    pairs = {(t.kind.name, t.measure.name) for f in forms.values() for t in f.terms}
    assert pairs == {
        (k.name, m.name)
        for k in LIMIT_KINDS.values()
        for m in RISK_MEASURES.values()
        if m.deterministic == k.deterministic and k.name not in LATERAL_KINDS
    }
    aux = {k: interior_aux(f, e0) for k, f in forms.items()}
    grads = _gradients(e0, forms, aux)

    def f(z):
        e = ev.evaluate(z, derivatives=False)
        if e.gradients is None:
            # Formulation.rows always computes the gradients too (the solvers only call it on
            # evaluations with derivatives); the row values do not depend on them, so the
            # derivative-free evaluations of the FD get placeholder zero gradients
            zero = {n: np.zeros((e.weights.size, e.z.size)) for n in SMOOTH}
            e = dataclasses.replace(e, gradients=zero)
        return _outputs(e, forms, aux)

    sweeps = [sweep(f, z0, j, Z_SCALE[j]) for j in range(3)]
    return SimpleNamespace(
        name=request.param,
        study=study,
        ev=ev,
        z0=z0,
        e0=e0,
        forms=forms,
        aux=aux,
        grads=grads,
        sweeps=sweeps,
    )


def test_evaluator_matches_the_quantity_function(evaluator_study, scenario):
    """The evaluator runs the same quantity Function (loaded from the cache): its values at z0
    are the quantity Function's at p_k = (z0, dW_k), bit for bit, and its forward sensitivities
    are the reverse-mode chain rule dq/dz + dq/ddW d dW/d f_c to 1e-12."""
    es = evaluator_study
    e0, sc = es.e0, es.e0.scenarios
    K = {"gauss": 3, "sample": 3, "nominal": 1}[es.name]
    assert e0.weights.size == K and np.all(e0.values["converged"] == 1)
    idx = [QUANTITIES.index(n) for n in SMOOTH]
    # the lateral quantities, not computed without a lateral limit, are NaN in the Function's
    # output and left out of the evaluation
    held = [QUANTITIES.index(n) for n in e0.values]
    absent = [i for i, n in enumerate(QUANTITIES) if n not in e0.values]
    assert [QUANTITIES[i] for i in absent] == list(LATERAL_QUANTITIES)
    for k in range(K):
        p = np.array([*es.z0, sc.deviations[k]])
        q, dq = (np.array(x) for x in scenario.jac(p))
        np.testing.assert_array_equal(np.array([e0.values[n][k] for n in e0.values]), q[held, 0])
        assert np.all(np.isnan(q[absent]))
        for n, i in zip(SMOOTH, idx, strict=True):
            expected = dq[i, :3] + np.array([dq[i, 3] * sc.d_deviations[k], 0.0, 0.0])
            # the evaluator's forward sensitivities (the chain rule in the seeds) against the
            # reverse-mode Jacobian of the quantity Function: the same derivative, summed in
            # another order
            scale = np.abs(expected).max()
            np.testing.assert_allclose(e0.gradients[n][k], expected, rtol=1e-12, atol=1e-13 * scale)
    if es.name == "nominal":
        assert np.all(sc.deviations == 0) and np.all(sc.d_deviations == 0)
    else:
        # the Beta reparameterisation moves the scenarios with f_c: d dW_k / d f_c is not zero
        assert np.all(np.abs(sc.d_deviations) > 1e-6)
    # the evaluator's derivative-free Function (mapped over the K scenarios) gives the same
    # values, column by column
    P = np.vstack(
        [
            np.repeat(np.asarray(es.z0, float)[:, None], K, axis=1),
            sc.deviations,
            np.repeat(TAIL[:, None], K, axis=1),  # ideal gains (unused), the case's model
        ]
    )
    Q = np.array(es.ev.fun(P))
    assert Q.shape == (len(QUANTITIES), K)
    for k in range(K):
        np.testing.assert_array_equal(Q[held, k], np.array([e0.values[n][k] for n in e0.values]))


def _group(name: str) -> str:
    if name in SMOOTH:
        return "quantities"
    if name == "weights":
        return "weights"
    if name.startswith("limit:"):
        return "limits"
    return "formulation"


#: the flow derivative of a chance row on the hole cleaning: the logistic (width 0.02 max)
#: multiplies the curvature of the concentration in U_in (c moves by about 0.66 c per m/s, 33
#: widths of the logistic): measured truncation constants 73 .. 88 (the buckling expectation
#: row's: 7e-4), so that its model's minimum is 1.3e-8 .. 1.5e-8 (errors within 1.0 times the
#: model, best 4.2e-9 .. 4.9e-9; the buckling expectation row's minimum: 6.9e-10, Gauss)
CHANCE_FLOW_RESOLUTION = 5e-8


def _resolution(name: str, j: int) -> float:
    """Z_RESOLUTION, except for the flow derivative of the outputs that depend on the flow
    through Q, f_c,cr or the pump pressure (buckling, hole cleaning, pump): 1e-8, and
    CHANCE_FLOW_RESOLUTION for a hole-cleaning chance row. The stick-slip, top-drive torque,
    top-drive power and MSE limits depend on the flow only through the dynamics."""
    dynamic_kinds = ("stick_slip", "top_drive_torque", "top_drive_power", "mse")
    dynamic_only = (
        name in SMOOTH or name.startswith("objective:") or any(k in name for k in dynamic_kinds)
    )
    if j == 1 and name.endswith("hole_cleaning:chance"):
        return CHANCE_FLOW_RESOLUTION
    return 1e-8 if j == 1 and not dynamic_only else Z_RESOLUTION[j]


GROUPS = ("quantities", "weights", "limits", "formulation")


@pytest.mark.parametrize("group", GROUPS)
@pytest.mark.parametrize("j", range(3), ids=DECISION_IDS)
def test_evaluator_gradients_match_finite_differences(request, evaluator_study, j, group):
    """Gradients w.r.t. z = (f_c, U_in, Omega) of the per-scenario values (chain rule through
    the Beta scenarios), the weights, the limit quantities (stick_slip, buckling, hole_cleaning,
    pump) and the formulations' objective and rows, against FD of the derivative-free
    evaluation (the aux variables fixed). Exactly zero derivatives (the pump w.r.t. f_c and
    Omega, the weights w.r.t. the flow and the speed, the sample rule's weights) must have
    exactly zero FD. Every table is printed (pytest -s). Measured model minima: f_c 2.5e-8,
    Omega 2.3e-8, U_in 1.6e-5 (dynamics only) and 2.7e-9 (buckling, hole cleaning, pump);
    best errors e.g. Gauss d rop/d f_c 1.7e-10, d severity_smooth/d Omega 8.7e-10 (stick-slip
    limit), chance row d/d f_c 1.2e-10; every error within 3.1 times the model."""
    es = evaluator_study
    sw = es.sweeps[j]
    names = [n for n in es.grads if _group(n) == group]
    assert names
    failures = []
    for name in names:
        exact = es.grads[name][:, j]
        label = f"{es.name} d{name}/d{DECISION_IDS[j]}"
        try:
            if np.all(exact == 0):
                assert_zero_derivative(sw, name, exact, label)
                print(f"{label}: zero, FD zero")
                continue
            st = analyse(sw, name, exact, label)
            print(st.table())
            check(st, _resolution(name, j))
        except AssertionError as err:
            failures.append(str(err))
    assert not failures, "\n".join(failures)


def test_formulation_aux_gradients(evaluator_study):
    """The rows are linear in the aux variables: their aux gradients are exact differences."""
    es = evaluator_study
    for label, form in es.forms.items():
        aux0 = es.aux[label]
        rows0 = form.rows(es.e0, aux0)
        for i in range(form.n_aux):
            a = aux0.copy()
            a[i] += 1.0
            rows1 = form.rows(es.e0, a)
            for r0, r1 in zip(rows0, rows1, strict=True):
                assert r1.value - r0.value == pytest.approx(r0.grad_aux[i], abs=1e-12), (
                    label,
                    r0.name,
                    i,
                )


# ------------------------------------------------------------------------------------------------
# 4. The critical bit force of the flow
# ------------------------------------------------------------------------------------------------

U_MAX = 3.15  # the evaluator's range: the study's upper flow bound 3 m/s times 1.05


@pytest.fixture(scope="module")
def critical(case, model):
    crit = CriticalBitForce(model, U_MAX)
    us = np.linspace(0.0, U_MAX, 22)

    def exact(u):
        return critical_bit_force(model.fe, fluid_state(case, model.fe.mesh, float(u)))

    ex = np.array([exact(u) for u in us])
    return SimpleNamespace(crit=crit, us=us, exact=ex, exact_fn=exact)


def _noise_of_exact(us, ex) -> float:
    """Round-off scatter of the exact eigen-solves: the residual standard deviation of a
    least-squares cubic in U^2 through them (f_c,cr is a smooth function of U^2 whose cubic
    fit error is far below the solver's round-off, 1e-14 relative, so the residuals are the
    round-off)."""
    s = us**2
    coef = np.polyfit(s, ex, 3)
    res = ex - np.polyval(coef, s)
    return float(np.sqrt(np.sum(res**2) / (s.size - 4)))


def test_critical_bit_force_fit(critical):
    """The fit against exact eigen-solves at 22 flows over [0, U_MAX] (the ends [0, 0.36] and
    [3.13, 3.15] m/s lie outside the outermost Chebyshev points: extrapolation), within the
    reported max_fit_error plus three standard deviations of the exact solve's round-off (the
    error at any flow is the fit's error against the smooth truth, which max_fit_error samples
    at the midpoints, plus the round-off of the exact solve there). Measured: max_fit_error
    3.1e-9 N, errors <= 2.4e-9 N, round-off 0.9e-9 N (of f_c,cr = 1.03e5 N): the fit is exact
    to the solver's round-off (f_c,cr is nearly linear in U^2)."""
    c = critical
    fit = np.array([c.crit(u) for u in c.us])
    err = np.abs(fit - c.exact)
    sigma = _noise_of_exact(c.us, c.exact)
    bound = c.crit.max_fit_error + 3 * sigma
    info = f"errors {err.max():.2e} N, max_fit_error {c.crit.max_fit_error:.2e}, noise {sigma:.2e}"
    assert np.all(err <= bound), info
    assert 0 <= c.crit.max_fit_error < 1e-6 * c.exact.max(), info
    # the physics: f_c,cr falls with the flow (103.26 kN at 0.5 m/s, 102.95 kN at 3 m/s)
    assert c.crit(0.5) == pytest.approx(103.26e3, abs=10) and c.crit(3.0) == pytest.approx(
        102.95e3, abs=10
    )


@pytest.mark.parametrize("u", [0.5, 1.5, 3.0])
def test_critical_bit_force_derivative(critical, u):
    """derivative(u) against FD of the fit itself (the chain rule d/dU p(U^2) = 2 U p'(U^2)),
    with the step study; and the fit's derivative against the exact one: the same central FD
    at h = 0.1 m/s of the fit and of the exact eigen-solves, fd_h(fit) - fd_h(exact) = the mean
    of fit' - f_c,cr' over [u - h, u + h], is within (max_fit_error + 3 sigma) / h (the fit's
    error bound at u +- h, test above; measured 3e-9 against 5.8e-8 N s/m, of 35 .. 209)."""
    c = critical

    def f(x):
        return {"fit": np.array([c.crit(float(x[0]))])}

    d = c.crit.derivative(u)
    st = analyse(sweep(f, [u], 0, 0.1), "fit", d, f"dfcr/dU at {u} m/s")
    print(st.table())
    check(st, 1e-8)
    h = 0.1
    fd_exact = (c.exact_fn(u + h) - c.exact_fn(u - h)) / (2 * h)
    fd_fit = (c.crit(u + h) - c.crit(u - h)) / (2 * h)
    sigma = _noise_of_exact(c.us, c.exact)
    bound = (c.crit.max_fit_error + 3 * sigma) / h
    assert abs(fd_fit - fd_exact) <= bound, (fd_fit, fd_exact, bound)
    assert d < 0  # more flow, less critical force
    assert c.crit.derivative(0.0) == 0.0  # a function of U^2


def test_evaluator_critical_bit_force_is_the_fit(evaluator_study, critical):
    es = evaluator_study
    u = float(es.z0[1])
    assert es.e0.critical_bit_force == pytest.approx(critical.crit(u), rel=1e-14)
    assert es.e0.critical_bit_force_grad == pytest.approx(critical.crit.derivative(u), rel=1e-12)


class _LoadedStudy:
    """A study whose loading built the model and the critical bit force (``study.model``,
    ``study.critical_bit_force``); every other attribute is the wrapped study's."""

    def __init__(self, study, model, critical_bit_force) -> None:
        self._study = study
        self.model = model
        self.critical_bit_force = critical_bit_force

    def __getattr__(self, name):
        return getattr(self._study, name)


@pytest.fixture(scope="module")
def short_crit(model):
    """The critical-force fit of the short Gauss study's flow range, [0, 1.05 U_max], built
    from the module's model (not the one the study's loading built)."""
    study = short_study("gauss")
    return CriticalBitForce(model, study.inlet_velocity.upper * CRITICAL_FLOW_MARGIN)


def test_evaluation_shares_the_model_and_critical_force_of_the_study(model, short_crit):
    """The evaluator and the out-of-sample check use the study's model and f_c,cr when its
    loading built them (one model, one fit for validation and evaluation), and otherwise build
    the same fit: over [0, 1.05 U_max], bit for bit."""
    study = short_study("gauss")
    crit = short_crit
    assert crit.u_max == study.inlet_velocity.upper * CRITICAL_FLOW_MARGIN
    loaded = _LoadedStudy(study, model, crit)
    assert study_model(loaded) is model
    assert study_critical_bit_force(loaded) is crit
    ev = ScenarioEvaluator.from_study(loaded, nominal=True, compiler=None, derivatives=False)
    assert ev.model is model and ev.crit is crit
    e = ev.evaluate(study.start_point(), derivatives=False)
    assert e.critical_bit_force == crit(float(study.start_point()[1]))
    # a plain function as the study's critical bit force has no derivative: the fit is built
    assert study_critical_bit_force(_LoadedStudy(study, model, crit.__call__), model) is not crit
    bare = _LoadedStudy(study, None, None)
    own = study_critical_bit_force(bare, model)
    assert own is not crit
    np.testing.assert_array_equal(own.coef, crit.coef)
    assert study_model(bare) is not model


def test_a_changed_study_does_not_reuse_a_stale_model_or_fit(model, short_crit):
    """A study changed after loading (another case, a wider flow range) gets its own model and
    fit instead of the ones its loading built."""
    study = short_study("gauss")
    crit = short_crit
    other_case = dataclasses.replace(
        study.case, fluid=dataclasses.replace(study.case.fluid, density=1300.0)
    )
    moved = _LoadedStudy(dataclasses.replace(study, case=other_case), model, crit)
    assert study_model(moved) is not model and study_model(moved).case == other_case
    assert study_critical_bit_force(moved) is not crit
    wider = dataclasses.replace(
        study, inlet_velocity=dataclasses.replace(study.inlet_velocity, upper=3.5)
    )
    fit = study_critical_bit_force(_LoadedStudy(wider, model, crit))
    assert fit is not crit and fit.u_max == 3.5 * CRITICAL_FLOW_MARGIN


# ------------------------------------------------------------------------------------------------
# 5. The smooth max and min are upper bounds within tau log N
# ------------------------------------------------------------------------------------------------


def _bounds(q: dict, omega: float, tau_w: float, tau_f: float, n: int) -> tuple[float, float]:
    """(smooth - exact) / (tau log N) of the severity and of WOB max."""
    sev = (q["severity_smooth"] - q["severity"]) * omega / (tau_w * math.log(n))
    wob = (q["wob_max_smooth"] - q["wob_max"]) / (tau_f * math.log(n))
    return sev, wob


@pytest.mark.parametrize("setpoint", list(SETPOINTS))
def test_smooth_max_is_an_upper_bound(scenario, setpoint):
    """severity <= severity_smooth <= severity + tau_w log N / Omega and wob_max <=
    wob_max_smooth <= wob_max + tau_f log N (N = 1001 samples of the window), at the file's
    temperatures and, on the virtual machine, at a large temperature where the bound is nearly
    attained (every sample within << tau of the max: the excess is tau log N minus at most the
    spread) and a small one where the smooth values approach the exact ones. The lower bound
    holds exactly in floating point (the sum of the exponentials contains exp(0) = 1)."""
    p = SETPOINTS[setpoint]
    n = scenario.window.n_steps - scenario.window.first + 1
    assert n == 1001
    omega = float(p[2])
    cases = [(scenario.fun, TAU_W, TAU_F)]
    for tau_w, tau_f in ((100.0, 1e6), (1e-3, 1e-2)):
        fun = quantity_function(scenario.rs, scenario.sym, scenario.window, tau_w, tau_f)
        cases.append((fun, tau_w, tau_f))
    for fun, tau_w, tau_f in cases:
        q = quantities(fun, p)
        assert q["severity_smooth"] >= q["severity"], (tau_w, q)
        assert q["wob_max_smooth"] >= q["wob_max"], (tau_f, q)
        sev, wob = _bounds(q, omega, tau_w, tau_f, n)
        assert sev <= 1 + 1e-12 and wob <= 1 + 1e-12, (tau_w, tau_f, sev, wob)
        if tau_w == 100.0:
            assert sev > 0.999 and wob > 0.999, (sev, wob)
        print(f"{setpoint} tau_w={tau_w} tau_f={tau_f}: excess / (tau log N) {sev:.4f} {wob:.4f}")


def test_smooth_max_bound_on_evaluator_scenarios(evaluator_study):
    """The bounds on the evaluator's scenarios, and its exact limit quantities are the exact
    (not the smooth) ones."""
    es = evaluator_study
    v = es.e0.values
    n = int(round((T_END - T_A) / short_options().dt)) + 1
    omega = float(es.z0[2])
    assert np.all(v["severity_smooth"] >= v["severity"])
    assert np.all(v["wob_max_smooth"] >= v["wob_max"])
    sev = (v["severity_smooth"] - v["severity"]) * omega / (TAU_W * math.log(n))
    wob = (v["wob_max_smooth"] - v["wob_max"]) / (TAU_F * math.log(n))
    assert np.all(sev <= 1 + 1e-12) and np.all(wob <= 1 + 1e-12), (sev, wob)
    np.testing.assert_array_equal(es.e0.limit("stick_slip").exact, v["severity"])
    np.testing.assert_array_equal(
        es.e0.limit("buckling").exact, v["wob_max"] / es.e0.critical_bit_force
    )
