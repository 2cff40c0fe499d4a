"""Consistency of the reduced dynamics (docs/model.md sections 6-7).

1. The CasADi setup, step, forces and rollout against the loop-based NumPy transcription
   (:class:`drillopt.dynamics.reference.NumpyReference`).
2. The compiled rollout against the same Function on CasADi's virtual machine; the code cache and
   the fall-backs to the virtual machine.
3. CasADi's derivatives of a short run against central finite differences (with a study of the
   finite-difference error that picks the step).
4. :class:`drillopt.dynamics.results.Result`: NetCDF round trip and the stick-slip metrics.
5. Errors: bad options, a diverging run, a step that does not converge.

Numbers quoted in comments were measured on the seed case (ritto2009, 32 modes).

The step imposes the top rotation on the accelerations (b^T a = 0 with b^T q0 = 0 and
b^T v0 = Omega), so nothing in it subtracts quantities of size Omega t / h^2: CasADi and NumPy
agree to a few ulps of each quantity's scale, over single steps and over rollouts.
"""

from __future__ import annotations

import dataclasses
import math
import re

import casadi as ca
import numpy as np
import pytest
import xarray as xr

from drillopt.dynamics.compile import compiled, find_compiler
from drillopt.dynamics.forces import bit_rock, contact
from drillopt.dynamics.newmark import BETA, CONSTANTS, build_functions
from drillopt.dynamics.reference import NumpyReference
from drillopt.dynamics.results import Result, stick_slip_metrics
from drillopt.dynamics.simulation import SimulationError, simulate, simulator
from drillopt.dynamics.system import N_PARAMETERS, P_INDEX, DynamicsOptions, reduced_system
from drillopt.io.case import Basis
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model

EPS = np.finfo(float).eps
#: CasADi against NumPy for one evaluation (setup, step, forces), relative to the scale of the
#: terms; measured differences are 1e-18 .. 3e-15, so 1e-10 only fails on a real discrepancy
TOL = 1e-10
#: the time step of each correction method: fixed point at a step where it converges
#: (dt = 2e-3 does not converge at the first step, see test_nonconvergence_raises)
METHOD_DT = {"newton": 1e-3, "fixed-point": 1e-4}
#: an initial deflection of the first lateral mode in both planes puts the collars (clearance
#: 35.7 mm) in contact: radius sqrt(2) 30 mm = 42.4 mm, a 6.7 mm penetration, f_n = 6.7e5 N
CONTACT_DEFLECTION = 0.03
#: a non-zero hook-load deviation, so that the constant force f_const is exercised
HOOK_DEVIATION = 5e3


def options(**kw) -> DynamicsOptions:
    """Options with every field this file relies on stated (defaults may change)."""
    base = dict(
        dt=1e-3,
        t_end=1.0,
        method="newton",
        tol=1e-10,
        max_iter=30,
        start="seed",
        steady_perturbation=0.01,
        initial_deflection=0.0,
        eccentricity=0.0,
    )
    base.update(kw)
    return DynamicsOptions(**base)


def rel(a, b, scale=None) -> float:
    """max |a - b| / scale (default max |b|)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    s = np.abs(b).max() if scale is None else scale
    return float(np.abs(a - b).max() / s) if s > 0 else float(np.abs(a - b).max())


def dense(x) -> np.ndarray:
    return np.array(ca.DM(x).full()).squeeze()


#: a private code-generation cache for this module (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("private_codegen_cache")


@pytest.fixture(scope="module")
def case():
    return load_case("ritto2009")


@pytest.fixture(scope="module")
def model(case):
    return build_model(case)


@dataclasses.dataclass
class System:
    rs: object
    sym: object
    p: np.ndarray
    consts: list
    x0: np.ndarray
    ref: NumpyReference

    @property
    def n(self) -> int:
        return self.rs.n


#: a basis of 6 modes (1 axial, 1 torsional, 2 lateral, 2 rigid) for the compiled code that
#: is not the production check of the seed case (test_compiled_rollout_is_bitwise_vm_and_cached):
#: its rollout compiles in a fraction of the full basis' time, and the bits against the virtual
#: machine are a property of the code path, not of the model's size
SMALL_BASIS = Basis(axial=1, torsional=1, lateral=2, rigid=2)


@pytest.fixture(scope="module")
def small_case(case):
    return case.replace(basis=SMALL_BASIS)


@pytest.fixture(scope="module")
def small_model(small_case):
    return build_model(small_case)


@pytest.fixture(scope="module")
def systems(case, model):
    """systems(**options) -> System, built once per set of options."""
    return _systems(case, model)


@pytest.fixture(scope="module")
def small_systems(small_case, small_model):
    """systems on the small basis (:data:`SMALL_BASIS`)."""
    return _systems(small_case, small_model)


def _systems(case, model):
    cache: dict = {}

    def get(**kw) -> System:
        key = tuple(sorted(kw.items()))
        if key not in cache:
            rs = reduced_system(case, model.reduced, options(**kw))
            sym = build_functions(rs)
            p = rs.default_parameters(case)
            p[3] = HOOK_DEVIATION
            out = sym.setup(p)
            cache[key] = System(rs, sym, p, list(out[:-1]), dense(out[-1]), NumpyReference(rs, p))
        return cache[key]

    return get


def method_system(systems, method: str, **kw) -> System:
    return systems(method=method, dt=METHOD_DT[method], **kw)


# ------------------------------------------------------------------------------------------------
# 1. CasADi against NumPy
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("deflection", [0.0, CONTACT_DEFLECTION], ids=["centred", "deflected"])
@pytest.mark.parametrize("start", ["seed", "steady"])
@pytest.mark.parametrize("method", ["newton", "fixed-point"])
def test_setup_constants_match_numpy(systems, method, start, deflection):
    s = method_system(systems, method, start=start, initial_deflection=deflection)
    ref = s.ref
    # NumPy inverts the bordered matrix densely (LU), CasADi block by block (QR): both are
    # backward stable, so they differ by ~cond(A) eps; the tolerance must be far above that
    n = s.n
    h = s.rs.options.dt
    S = ref.M + 0.5 * h * ref.C + BETA * h * h * ref.K
    A = np.block([[S, -ref.b[:, None]], [ref.b[None, :], np.zeros((1, 1))]])
    assert np.linalg.cond(A) * EPS < 1e-3 * TOL
    expected = {
        "P": ref.P,
        "pc": ref.pc,
        "Pl": ref.Pl,
        "sc": ref.sc,
        "C": ref.C,
        "K": ref.K,
        "PB": ref.PB,
        "G": ref.G,
        "f_const": ref.f_const,
    }
    assert set(expected) == set(CONSTANTS)
    for name, const in zip(CONSTANTS, s.consts, strict=True):
        got = dense(const).reshape(np.shape(expected[name]))
        err = rel(got, expected[name])
        assert err < TOL, f"{name}: relative difference {err:.2e}"  # measured <= 2e-15
    assert np.abs(ref.f_const).max() > 0
    x0 = ref.initial_state()
    for part, sl in (("q0", slice(0, n)), ("v0", slice(n, 2 * n)), ("a0", slice(2 * n, 3 * n))):
        if np.abs(x0[sl]).max() == 0:
            assert np.abs(s.x0[sl]).max() == 0, part
            continue
        err = rel(s.x0[sl], x0[sl])
        assert err < TOL, f"{part}: relative difference {err:.2e}"  # measured <= 4e-15


@pytest.fixture(scope="module")
def states(systems):
    """Named states (x, t) to step from, generated by the CasADi Newton rollout (dt = 1e-3)."""
    out = {}
    seed = systems(start="seed")
    steady = systems(start="steady")
    out["seed x0"] = (seed.x0, 0.0)
    out["steady x0"] = (steady.x0, 0.0)
    # stick-slip: the state of lowest bit speed in 4-5.5 s (about 1.2 rad/s, Omega = 10.5 rad/s)
    n_steps = 5500
    X = np.array(seed.sym.rollout(n_steps)(seed.x0, 0.0, seed.p, *seed.consts)[0]).T
    w_bit = X[:, seed.n : 2 * seed.n] @ seed.rs.rows["bit_torsion"]
    k = 4000 + int(np.argmin(w_bit[4000:]))
    assert w_bit[k] < 0.2 * seed.p[2]  # it is a stick-slip run, the bit nearly stops
    out["stick"] = (X[k], (k + 1) * 1e-3)
    X = np.array(steady.sym.rollout(300)(steady.x0, 0.0, steady.p, *steady.consts)[0]).T
    out["steady t=0.3"] = (X[-1], 0.3)
    defl = systems(start="seed", initial_deflection=CONTACT_DEFLECTION)
    # the deflected collars stay on the wall for 18 steps (f_n 6.7e5 N falling to 2.8e4 N)
    X = np.array(defl.sym.rollout(8)(defl.x0, 0.0, defl.p, *defl.consts)[0]).T
    out["contact t=0.008"] = (X[-1], 0.008)
    out["contact steady x0"] = (
        systems(start="steady", initial_deflection=CONTACT_DEFLECTION).x0,
        0.0,
    )
    return out


STATES = ["seed x0", "steady x0", "stick", "steady t=0.3", "contact t=0.008", "contact steady x0"]


def normal_force(rs, x) -> np.ndarray:
    n = rs.n
    q, v = x[:n], x[n : 2 * n]
    *_, f_n = contact(
        rs.rows["v"] @ q,
        rs.rows["w"] @ q,
        rs.rows["torsion"] @ v,
        rs.clearance,
        rs.contact_stiffness,
        rs.contact_friction,
        rs.outer_radius,
    )
    return f_n


def test_contact_states_are_in_contact(systems, states):
    s = systems()
    for name in STATES:
        x, _ = states[name]
        f_n = normal_force(s.rs, x)
        fc = s.ref.contact_force(x[: s.n], x[s.n : 2 * s.n])
        if name.startswith("contact"):
            # penetration of several mm at k_ip = 1e8 N/m: f_n of order 1e5-1e6 N
            assert f_n.max() > 1e5, name
            assert np.abs(fc).max() > 1e2, name
        else:
            # out of contact the smoothed ramp leaves k_ip d^2 / (4 c) < 1e-5 N
            assert f_n.max() < 1e-4, name


@pytest.mark.parametrize("state", STATES)
@pytest.mark.parametrize("method", ["newton", "fixed-point"])
def test_single_step_matches_numpy(systems, states, method, state):
    s = method_system(systems, method)
    x, t = states[state]
    t1 = t + s.rs.options.dt
    x1, lam, its, conv = s.sym.step(x, t1, s.p, *s.consts)
    x1 = dense(x1)
    r1, rlam, rits, rconv = s.ref.step(x, t1)
    n = s.n
    assert bool(float(conv)) and rconv, "the correction must converge at this dt"
    assert int(float(its)) == rits  # same iterations, so the same arithmetic is compared
    errs = {
        "q": rel(x1[:n], r1[:n]),
        "v": rel(x1[n : 2 * n], r1[n : 2 * n]),
        "a": rel(x1[2 * n :], r1[2 * n :]),
        "lambda": rel(float(lam), rlam),
    }
    # measured: q <= 1e-19, v <= 4e-18, lambda <= 2e-14; a <= 5e-15 except near the steady
    # state (a small against the forces that balance: 3.5e-13)
    bad = {k: v for k, v in errs.items() if not v < TOL}
    assert not bad, f"relative differences {errs}"


@pytest.mark.parametrize("eccentricity", [0.0, 0.01], ids=["no-unbalance", "unbalance"])
def test_forces_match_numpy(systems, states, eccentricity):
    s = systems(eccentricity=eccentricity)
    if eccentricity:
        assert np.abs(s.rs.unbalance).max() > 0
    n = s.n
    for name in STATES:
        x, t = states[name]
        for tt in (t, t + 0.123):  # the unbalance force turns with Omega t
            q, v = x[:n], x[n : 2 * n]
            f = dense(s.sym.forces(q, v, tt, s.p))
            fr = s.ref.forces(q, v, tt)
            # the bit force f_bit + f_c is a deviation: its terms are of size f_c = 1e5 N, so
            # the scale is max(|f|, |B| f_c); measured differences <= 3e-16 of it
            scale = max(np.abs(fr).max(), np.abs(s.ref.B).max() * s.p[0])
            err = rel(f, fr, scale)
            assert err < TOL, f"{name}, t = {tt}: relative difference {err:.2e}"


def test_bit_jacobian_matches_ad(systems):
    """The NumPy Newton step uses a closed-form Jacobian of the bit-rock law, the CasADi step the
    AD one: they must agree, or the iteration counts (and the steps) would differ."""
    s = systems()
    y = ca.SX.sym("y", 2)
    f_bit, t_bit = bit_rock(y[0], y[1], *s.rs.bit_rock)
    jac = ca.Function("bit_jac", [y], [ca.jacobian(ca.vertcat(f_bit, t_bit), y)])
    for rop in (3.6e-3, 1e-4, 0.0, -1e-3):
        for w in (10.47, 2.0, 0.3, 1e-3, 0.0, -0.5):
            J_ad = np.array(jac([rop, w]))
            J_np = s.ref._jacobian(np.array([rop, w]))
            err = rel(J_np, J_ad)
            assert err < TOL, f"y = ({rop}, {w}): relative difference {err:.2e}"


#: rollouts compared step by step (method, start, initial deflection)
ROLLOUTS = [
    ("newton", "seed", 0.0),
    ("newton", "steady", 0.0),
    ("fixed-point", "seed", 0.0),
    ("fixed-point", "steady", 0.0),
    ("newton", "seed", CONTACT_DEFLECTION),
]


@pytest.mark.parametrize(("method", "start", "deflection"), ROLLOUTS)
def test_rollout_matches_numpy(systems, method, start, deflection):
    """400 steps from the same x0 (CasADi's), both implementations, the same iterations.

    The imposed rotation acts on the accelerations (b^T a = 0), so no step subtracts large
    numbers and round-off does not grow beyond the physical error propagation: after 400 steps
    the measured worst differences, relative to the largest value of the run, are q 9e-16,
    v 2e-15, a 2e-12 (steady start: a near equilibrium is small against the forces; 9e-15 for the
    others), lambda 4e-14.
    """
    s = method_system(systems, method, start=start, initial_deflection=deflection)
    n, N = s.n, 400
    X, lam, its, conv = (np.array(o) for o in s.sym.rollout(N)(s.x0, 0.0, s.p, *s.consts))
    X = X.T
    lam, its, conv = lam.ravel(), its.ravel(), conv.ravel()
    Xr, lamr, itsr, convr = s.ref.run(N, x0=s.x0)
    assert conv.all() and convr.all()
    np.testing.assert_array_equal(its, itsr)
    errs = {
        "q": rel(X[:, :n], Xr[:, :n]),
        "v": rel(X[:, n : 2 * n], Xr[:, n : 2 * n]),
        "a": rel(X[:, 2 * n :], Xr[:, 2 * n :]),
        "lambda": rel(lam, lamr),
    }
    assert all(e < TOL for e in errs.values()), f"relative differences {errs}"


def test_steady_start_satisfies_top_speed(systems):
    s = systems(start="steady")
    n, omega, b = s.n, s.p[2], s.ref.b
    # x0 from the NumPy transcription has the same defect
    assert abs(b @ s.ref.initial_state()[n : 2 * n] - omega) <= 1e-12 * omega
    X = np.array(s.sym.rollout(50)(s.x0, 0.0, s.p, *s.consts)[0]).T
    top_speed = np.concatenate([[b @ s.x0[n : 2 * n]], X[:, n : 2 * n] @ b])
    assert np.abs(top_speed - omega).max() <= 1e-9 * omega


# ------------------------------------------------------------------------------------------------
# 2. Compiled code against the virtual machine; the cache
# ------------------------------------------------------------------------------------------------

needs_compiler = pytest.mark.skipif(find_compiler() is None, reason="no C compiler")


def outputs(fun, args) -> list[np.ndarray]:
    return [np.array(o) for o in fun(*args)]


def assert_bitwise(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    for x, y in zip(a, b, strict=True):
        assert x.shape == y.shape and x.dtype == y.dtype
        assert x.tobytes() == y.tobytes()  # bit for bit, signed zeros and NaNs included


@needs_compiler
def test_compiled_rollout_is_bitwise_vm_and_cached(systems, small_systems, monkeypatch, tmp_path):
    monkeypatch.setenv("DRILLOPT_CACHE_DIR", str(tmp_path))
    # contact active: exercises the contact and bit-rock branches and the Newton iteration
    s = systems(initial_deflection=CONTACT_DEFLECTION)
    roll = s.sym.rollout(200)
    args = [s.x0, 0.0, s.p, *s.consts]
    first = compiled(roll)
    assert first.backend == "compiled", first.reason
    assert not first.cached and first.compile_time_s > 0
    assert first.library.startswith(str(tmp_path))
    vm = outputs(roll, args)
    assert np.isfinite(vm[0]).all() and np.all(vm[3] == 1)
    # -ffp-contract=off and no -ffast-math: the generated C does the VM's operations in order
    assert_bitwise(outputs(first.function, args), vm)

    again = compiled(roll)
    assert again.backend == "compiled" and again.cached
    assert again.compile_time_s == 0.0 and again.library == first.library
    assert_bitwise(outputs(again.function, args), vm)

    # the same name, different code (another tolerance, on the small basis: a quarter of the
    # full basis' compile): a new cache entry
    s2 = small_systems(initial_deflection=CONTACT_DEFLECTION, tol=1e-12)
    roll2 = s2.sym.rollout(200)
    args2 = [s2.x0, 0.0, s2.p, *s2.consts]
    assert roll2.name() == roll.name()
    other = compiled(roll2)
    assert other.backend == "compiled" and not other.cached and other.compile_time_s > 0
    assert other.library != first.library
    assert len(list(tmp_path.glob("*/*.so"))) == 2
    assert_bitwise(outputs(other.function, args2), outputs(roll2, args2))


@needs_compiler
def test_a_lower_optimisation_level_gives_the_same_bits(small_systems, monkeypatch, tmp_path):
    """``$DRILLOPT_OPT_LEVEL`` (-O1 for most of the test session, tests/conftest.py; this module
    keeps the default -O3) replaces -O3 in the flags, so in the cache key: the rollout with
    contact compiled at -O1 is another library, with the virtual machine's bits (IEEE semantics
    at every level: -ffp-contract=off, no -ffast-math). Another value is refused by name. On
    the small basis (:data:`SMALL_BASIS`)."""
    from drillopt.dynamics.compile import CFLAGS, compiler_flags

    monkeypatch.setenv("DRILLOPT_CACHE_DIR", str(tmp_path))
    s = small_systems(initial_deflection=CONTACT_DEFLECTION)
    roll = s.sym.rollout(200)
    args = [s.x0, 0.0, s.p, *s.consts]
    monkeypatch.delenv("DRILLOPT_OPT_LEVEL", raising=False)
    assert compiler_flags(("-O1",)) == (*CFLAGS, "-O1") and "-O3" in CFLAGS
    monkeypatch.setenv("DRILLOPT_OPT_LEVEL", "-O1")
    flags = compiler_flags()
    assert "-O1" in flags and "-O3" not in flags and len(flags) == len(CFLAGS)
    low = compiled(roll)
    assert low.backend == "compiled" and not low.cached, low.reason
    assert_bitwise(outputs(low.function, args), outputs(roll, args))
    assert len(list(tmp_path.glob("*/*.so"))) == 1
    for bad in ("O2", "-O4", "-Ofast", "3"):
        monkeypatch.setenv("DRILLOPT_OPT_LEVEL", bad)
        with pytest.raises(ValueError, match=rf"DRILLOPT_OPT_LEVEL: got '{bad}', expected one of"):
            compiled(roll)
    assert len(list(tmp_path.glob("*/*.so"))) == 1


@pytest.fixture(scope="module")
def short_options():
    return options(t_end=0.2, initial_deflection=CONTACT_DEFLECTION)


@pytest.fixture(scope="module")
def vm_result(small_case, small_model, short_options):
    """The short run with contact on the small basis (:data:`SMALL_BASIS`), on the virtual
    machine."""
    return simulate(small_case, short_options, model=small_model, compiler=None, keep_states=True)


def assert_same_dataset(a: xr.Dataset, b: xr.Dataset) -> None:
    xr.testing.assert_identical(a, b)
    for name in a.variables:
        assert a[name].values.tobytes() == b[name].values.tobytes(), name


@needs_compiler
def test_simulate_backends_agree_bitwise(
    small_case, small_model, short_options, vm_result, monkeypatch
):
    """simulate() compiled (the small basis: the full basis' rollout is compared bit for bit
    in test_compiled_rollout_is_bitwise_vm_and_cached), on the virtual machine, and with
    compiling switched off: the same dataset, every bit."""
    case, model = small_case, small_model
    assert vm_result.attrs["backend"] == "vm"
    res = simulate(case, short_options, model=model, compiler="auto", keep_states=True)
    assert res.attrs["backend"] == "compiled"
    assert_same_dataset(res.dataset, vm_result.dataset)

    monkeypatch.setenv("DRILLOPT_NO_COMPILE", "1")
    assert find_compiler() is None
    sim = simulator(case, short_options, model=model)  # compiler="auto"
    assert sim.rollout.backend == "vm" and sim.setup.backend == "vm"
    assert sim.rollout.reason and sim.rollout.library == ""
    res = sim.run(keep_states=True)
    assert res.attrs["backend"] == "vm"
    assert_same_dataset(res.dataset, vm_result.dataset)


def test_failing_compiler_falls_back_to_vm(
    systems, small_case, small_model, short_options, vm_result, caplog
):
    s = systems()
    roll = s.sym.rollout(50)
    cf = compiled(roll, compiler="/bin/false")
    assert cf.backend == "vm" and cf.function is roll and cf.library == ""
    assert cf.reason.startswith("compilation failed")
    assert "compiling rollout_50 failed" in caplog.text
    cf = compiled(roll, compiler="/nonexistent/cc")
    assert cf.backend == "vm" and "No such file" in cf.reason
    assert compiled(roll, compiler=None).backend == "vm"

    res = simulate(
        small_case, short_options, model=small_model, compiler="/bin/false", keep_states=True
    )
    assert res.attrs["backend"] == "vm"
    assert_same_dataset(res.dataset, vm_result.dataset)


# ------------------------------------------------------------------------------------------------
# 3. Derivatives: CasADi AD against central finite differences
# ------------------------------------------------------------------------------------------------

#: relative FD steps r; the step is r * FD_SCALE[j]
FD_STEPS = 10.0 ** -np.arange(0, 9)
#: largest steps: 10 kN of bit force (10 %), 1 rad/s (10 % of Omega), 10 kN of hook-load
#: deviation (2 sigma of the seed's hook load)
FD_SCALE = {0: 1e4, 2: 1.0, 3: 1e4}
#: the model parameters' largest steps, as fractions of their case values (10 %): the bit-rock
#: constants a2 and a4 and the mass-proportional damping (the stabilizers' stiffness has no
#: effect on this straight string: test_model_parameters_numpy_reference checks it)
FD_RELATIVE = {
    P_INDEX["bit_rock_a2"]: 0.1,
    P_INDEX["bit_rock_a4"]: 0.1,
    P_INDEX["rayleigh_mass"]: 0.1,
}
FD_RUN_STEPS = 400  # 0.4 s at dt = 1e-3


@pytest.fixture(scope="module", params=["seed", "steady"])
def fd_study(request, systems):
    """AD Jacobian of the final (q, v) of a 0.4 s run w.r.t. p, the FD error per step, and the
    round-off noise of the final state.

    The accelerations are left out: they follow from (q, v) through the equations of motion and
    are of another scale, so one relative error over the vector would only see them.
    """
    s = systems(start=request.param)
    n = s.n
    roll = s.sym.rollout(FD_RUN_STEPS)
    p = ca.MX.sym("p", N_PARAMETERS)
    out = s.sym.setup(p)
    final = roll(out[-1], 0.0, p, *out[:-1])[0][: 2 * n, -1]
    F = ca.Function("final_state", [p], [final])
    J = np.array(ca.Function("dfinal_dp", [p], [ca.jacobian(final, p)])(s.p))
    err = {}
    scales = {**FD_SCALE, **{j: f * abs(s.p[j]) for j, f in FD_RELATIVE.items()}}
    for j, scale in scales.items():
        e = []
        for r in FD_STEPS:
            dp = np.zeros(N_PARAMETERS)
            dp[j] = r * scale
            fd = (dense(F(s.p + dp)) - dense(F(s.p - dp))) / (2 * r * scale)
            e.append(rel(fd, J[:, j]))
        err[j] = np.array(e)
    # round-off noise of F, measured apart from the FD: F at p moved by 1-3 ulps in one entry
    # (the true change, < 1e-15 |dx/dp| |p|, is negligible) differs from F(p) by the difference of
    # two uncorrelated round-off patterns, as F(p + dp) - F(p - dp) does (measured max over 16:
    # 2.3e-13 seed, 8.5e-13 steady)
    f0 = dense(F(s.p))
    spread = []
    for j in range(4):
        for k in (-2, -1, 1, 3):
            pk = s.p.copy()
            pk[j] += k * np.spacing(pk[j])
            spread.append(np.abs(dense(F(pk)) - f0).max())
    noise = float(max(spread))
    return {"start": request.param, "J": J, "err": err, "noise": noise, "scale": scales}


@pytest.mark.parametrize("j", FD_RELATIVE, ids=["a2", "a4", "rayleigh_alpha"])
def test_ad_matches_finite_differences_model_parameters(fd_study, j):
    """The model parameters of p: the AD column is not zero, and the best central difference
    over the steps agrees with it to 1e-8 of max |dx/dp| (the response to alpha_R at the steady
    start is so nearly linear that the FD error is at round-off from the largest step on, so the
    truncation model of test_ad_matches_finite_differences does not apply; measured best errors
    4e-11 .. 7e-10)."""
    col = np.abs(fd_study["J"][:, j]).max()
    assert col > 0
    assert fd_study["err"][j].min() < 1e-8, fd_study["err"][j]


@pytest.mark.parametrize("j", [0, 2, 3], ids=["bit_force", "rotary_speed", "hook_deviation"])
def test_ad_matches_finite_differences(fd_study, j):
    """FD error model: truncation c_t r^2 plus round-off c_n / r.

    c_t comes from the largest step, where the error must fall by 100 per decade; c_n = noise /
    (scale max |dx/dp|), with the round-off noise of F measured apart (fixture). The FD error's
    round-off part is |rho+ - rho-| / (2 delta), so c_n / r is twice its typical size. The step
    is chosen where the two terms balance (the model's minimum, r* = (c_n / 2 c_t)^(1/3)); there
    the FD error must be within 3 times the model (a single sample of a heavy-tailed round-off:
    the worst of 24 FD differences was 3.8 times the worst ulp spread) and the model below 1e-9.
    A wrong derivative would show at r* as a floor above the model; with the model's minimum
    at 9e-11 .. 3.6e-10, this detects an AD error above 1e-9 of max |dx/dp|.

    Measured (seed start, p_3 = 5 kN; error relative to max |dx/dp|, r = 1 .. 1e-8):
      f_c:   9.8e-4 9.8e-6 9.8e-8 9.9e-10 1.3e-10 1.8e-9 2.1e-8 4.5e-7 3.4e-6
      Omega: 5.4e-4 4.7e-6 4.7e-8 4.7e-10 1.9e-10 6.9e-10 4.8e-9 5.9e-8 6.8e-7
      dW:    1.1e-3 1.1e-5 1.1e-7 1.1e-9 1.8e-10 8.4e-9 1.4e-8 2.3e-7 1.6e-6
    steady start: the same shape, best errors 1e-11 .. 2.6e-10 at r = 1e-3 .. 1e-5.
    """
    err = fd_study["err"][j]
    r = FD_STEPS
    table = " ".join(f"{x:.1e}" for x in err)
    assert 50 < err[0] / err[1] < 200, table  # truncation regime at the two largest steps
    c_t = err[0] / r[0] ** 2
    c_n = fd_study["noise"] / (fd_study["scale"][j] * np.abs(fd_study["J"][:, j]).max())
    model = c_t * r**2 + c_n / r
    i = int(np.argmin(model))
    info = (
        f"error {table}; model {' '.join(f'{x:.1e}' for x in model)}; "
        f"r* = {(c_n / (2 * c_t)) ** (1 / 3):.1e}"
    )
    assert err[i] <= 3 * model[i], info  # at the balanced step
    assert model[i] < 1e-9, info  # the comparison is tight: 9 digits of the derivative
    # the round-off regime: the error grows again at small steps (the V of the study); the
    # truncation side within 3 times the model, the round-off side within 10 times: there each
    # error is one sample of the round-off, measured up to 4.8 times the ulp-spread model with
    # NumPy 2.4 / SciPy 1.17 (within 3 with the builds the study was first made with; below it
    # by up to 40 at r = 1e-8: at a few thousand ulps of p the round-off patterns of
    # F(p + dp) and F(p - dp) are still partly the same)
    assert err[-1] > 10 * err[i], info
    assert np.all(err[: i + 1] <= 3 * model[: i + 1]), info
    assert np.all(err[i + 1 :] <= 10 * model[i + 1 :]), info


def test_ad_jacobian_is_not_trivial(fd_study):
    J = fd_study["J"]
    for j in (0, 2, 3):
        assert np.abs(J[:, j]).max() > 0 and np.isfinite(J[:, j]).all()


# ------------------------------------------------------------------------------------------------
# 4. Result: NetCDF round trip and metrics
# ------------------------------------------------------------------------------------------------


def test_netcdf_round_trip(vm_result, tmp_path):
    res = vm_result
    assert np.isnan(res["top_drive_torque"][0])  # no torque before the first step: NaN kept
    assert res["contact_force"].max() > 1e5  # the deflected run is in contact
    path = res.save(tmp_path / "run.nc")
    back = Result.load(path)
    xr.testing.assert_identical(back.dataset, res.dataset)
    assert back.attrs == res.attrs
    for name, var in res.dataset.variables.items():
        if var.dtype.kind == "f":
            assert back[name].dtype == var.dtype
            assert back[name].tobytes() == var.values.tobytes(), name
        else:
            np.testing.assert_array_equal(back[name], var.values)
    np.testing.assert_array_equal(back.time, res.time)
    assert back.steps == res.steps
    with pytest.raises(ValueError, match=r"path: got .*run\.txt"):
        res.save(tmp_path / "run.txt")


def test_netcdf_round_trip_keeps_dtypes(vm_result, tmp_path):
    back = Result.load(vm_result.save(tmp_path / "run.nc"))
    for name, var in vm_result.dataset.variables.items():
        assert back.dataset[name].dtype == var.dtype, name


OMEGA = 10.0
DT = 1e-3


@pytest.fixture(scope="module")
def synthetic():
    """10 s at 1 kHz: bit speed Omega + A sin(2 pi t), A = 0.5 Omega before 5 s and 0.95 Omega
    after; ROP 3e-3 m/s except -1e-4 m/s in [6, 7) s; WOB 1e5 + 1e3 sin(2 pi t) N."""
    t = np.arange(10001) / 1000.0  # exact: t = 0.25 and 0.75 s give sin = +-1 exactly
    amp = np.where(t < 5.0, 0.5 * OMEGA, 0.95 * OMEGA)
    w = OMEGA + amp * np.sin(2 * np.pi * t)
    rop = np.where((t >= 6.0) & (t < 7.0), -1e-4, 3e-3)
    f_bit = -(1e5 + 1e3 * np.sin(2 * np.pi * t))
    lam = 5e3 + 2e3 * np.cos(2 * np.pi * t)
    lam[0] = np.nan
    its = np.full(t.size, 2)
    its[0] = 0
    its[3000] = 7
    node_x = np.array([0.0, 800.0, 1600.0])
    lat = np.outer(np.abs(np.sin(np.pi * t / 10)), [0.0, 0.01, 0.02])
    return Result.from_arrays(
        time=t,
        node_x=node_x,
        attrs={"rotary_speed_rad_per_s": OMEGA},
        rop=rop,
        bit_speed=w,
        torque_on_bit=-4e3 + 0 * t,
        force_on_bit=f_bit,
        top_drive_torque=lam,
        hook_load=np.full(t.size, 9.78e5),
        lateral_displacement=lat,
        contact_force=1e3 * lat,
        iterations=its,
        converged=np.ones(t.size, bool),
    )


def tmean(x: np.ndarray, t: np.ndarray) -> float:
    return float(np.trapezoid(x, t) / (t[-1] - t[0]))


def test_metrics_on_a_known_signal(synthetic):
    t = synthetic.time
    # window [0, 4]: amplitude 0.5 Omega; max and min are attained exactly (t = 0.25, 0.75)
    m = synthetic.metrics(window=(0.0, 4.0))
    assert m["stick_slip_severity"] == pytest.approx(0.5, rel=4 * EPS)
    assert m["max_bit_speed_rad_per_s"] == pytest.approx(1.5 * OMEGA, rel=2 * EPS)
    assert m["min_bit_speed_rad_per_s"] == pytest.approx(0.5 * OMEGA, rel=2 * EPS)
    assert m["stick_time_fraction"] == 0.0  # never below 0.1 Omega
    assert m["mean_rop_m_per_s"] == pytest.approx(3e-3, rel=1e-14)
    assert m["mean_rop_m_per_h"] == pytest.approx(3e-3 * 3600, rel=1e-14)
    # whole periods of a sinusoid: the time mean is exact (to round-off, sum of 4000 terms)
    assert m["mean_wob_n"] == pytest.approx(1e5, rel=1e-13)
    assert m["max_wob_n"] == pytest.approx(1e5 + 1e3, rel=1e-14)
    assert math.isnan(m["first_negative_rop_s"]) and m["negative_rop_fraction"] == 0.0
    assert m["max_top_drive_torque_n_m"] == pytest.approx(7e3, rel=1e-14)  # NaN at t=0 skipped
    assert m["max_iterations"] == 7  # the step at t = 3 s
    assert m["window_start_s"] == 0.0 and m["window_end_s"] == 4.0

    # window [5, 10]: amplitude 0.95 Omega, stuck while sin(2 pi t) < -0.9 / 0.95
    m = synthetic.metrics(window=(5.0, 10.0))
    assert m["stick_slip_severity"] == pytest.approx(0.95, rel=4 * EPS)
    c = 0.9 / 0.95
    stuck = 0.5 - math.asin(c) / math.pi  # time fraction per period with sin < -c
    # sampling at 1000 points per period: the indicator is off by at most 2 samples per period
    assert m["stick_time_fraction"] == pytest.approx(stuck, abs=2e-3)
    assert m["max_iterations"] == 2
    # ROP -1e-4 on [6, 7): a fifth of the window, the first negative sample at 6 s
    assert m["first_negative_rop_s"] == 6.0
    assert m["negative_rop_fraction"] == pytest.approx(0.2, abs=2 * DT / 5.0)
    assert m["mean_rop_m_per_s"] == pytest.approx(0.8 * 3e-3 - 0.2 * 1e-4, rel=2e-3)

    # against NumPy on the selected samples, for windows ending off the grid too
    for win in [(0.0, 4.0), (5.0, 10.0), (1.2345, 7.5), None]:
        m = stick_slip_metrics(synthetic, win)
        ta, tb = (t[0], t[-1]) if win is None else win
        sel = (t >= ta - 1e-12) & (t <= tb + 1e-12)
        w = synthetic["bit_speed"][sel]
        ts = t[sel]
        assert m["stick_slip_severity"] == (w.max() - w.min()) / (2 * OMEGA)
        assert m["min_bit_speed_rad_per_s"] == w.min()
        assert m["max_lateral_displacement_m"] == synthetic["lateral_displacement"][sel].max()
        assert m["max_contact_force_n"] == synthetic["contact_force"][sel].max()
        # time means: the trapezoid rule and the sample mean differ by O(dt / window) < 2e-4
        for key, series, sign in [
            ("mean_rop_m_per_s", synthetic["rop"][sel], 1.0),
            ("mean_wob_n", synthetic["force_on_bit"][sel], -1.0),
        ]:
            assert m[key] == pytest.approx(sign * tmean(series, ts), rel=2e-4), key
        assert m["stick_time_fraction"] == pytest.approx(np.mean(w < 0.1 * OMEGA), abs=2e-4)
        assert m["window_start_s"] == ta and m["window_end_s"] == tb


@pytest.mark.parametrize("window", [(3.0, 2.0), (2.0, 2.0), (-1.0, 2.0), (5.0, 10.5)])
def test_metrics_bad_window(synthetic, window):
    with pytest.raises(ValueError, match=re.escape(f"window: got ({window[0]!r}, {window[1]!r})")):
        synthetic.metrics(window=window)


# ------------------------------------------------------------------------------------------------
# 5. Errors
# ------------------------------------------------------------------------------------------------

BAD_OPTIONS = [
    ("dt", 0.0),
    ("dt", -1e-3),
    ("dt", float("nan")),
    ("t_end", 0.0),
    ("t_end", -1.0),
    ("t_end", 5e-4),  # shorter than one step dt = 1e-3
    ("method", "rk4"),
    ("start", "cold"),
    ("tol", 0.0),
    ("tol", float("nan")),
    ("max_iter", 0),
    ("max_iter", 2.5),
    ("initial_deflection", -0.01),
    ("initial_deflection", float("nan")),
    ("eccentricity", -1e-3),
]


@pytest.mark.parametrize(("field", "value"), BAD_OPTIONS, ids=[f"{f}={v}" for f, v in BAD_OPTIONS])
def test_bad_options_raise(field, value):
    with pytest.raises(ValueError, match=re.escape(f"{field}: got {value!r}")):
        options(**{field: value})


def test_bad_steady_perturbation_raises():
    with pytest.raises(ValueError, match="steady_perturbation: got nan"):
        options(start="steady", steady_perturbation=float("nan"))


@pytest.fixture(scope="module")
def unstable(case):
    """A deliberately unstable string: Rayleigh mass damping alpha_R = -40 1/s (energy is fed in).
    A mode of frequency omega << |alpha_R| grows like exp(-alpha_R t) (root of
    s^2 + alpha_R s + omega^2 = 0), so the run blows past the divergence limit within ~0.5 s."""
    bad = case.replace(damping=dataclasses.replace(case.damping, rayleigh_mass=-40.0))
    return bad, build_model(bad)


def test_diverging_run_raises_with_partial_result(unstable):
    bad_case, bad_model = unstable
    opts = options(t_end=2.0)
    with pytest.raises(SimulationError) as info:
        simulate(bad_case, opts, model=bad_model, compiler=None)
    res, msg = info.value.result, str(info.value)
    assert res is not None and 0 < res.steps and res.t_end < opts.t_end
    t_fail = (res.steps + 1) * opts.dt  # the first step over the limit is not kept
    assert f"diverged at t = {t_fail:.6g} s (step {res.steps + 1})" in msg, msg
    assert "bit speed" in msg, msg  # the quantity out of range
    for name, var in res.dataset.data_vars.items():
        # the top drive's torque and power are not defined at step 0 (no step was taken)
        values = var.values[1:] if name in ("top_drive_torque", "top_drive_power") else var.values
        assert np.isfinite(values).all(), name
    assert res["converged"].all()  # the correction converged: a divergence, not a failed step
    # it is the instability, not the integrator: |w_bit - Omega| grows at rate -alpha_R = 40/s
    # (Newmark's growth factor per step is exp(s h) to O((s h)^3 / 12): 1.3e-4 relative here;
    # measured 40.009, the other modes still decaying out of the fit)
    t = res.time
    sel = t > 0.3
    rate = np.polyfit(
        t[sel], np.log(np.abs(res["bit_speed"][sel] - res.attrs["rotary_speed_rad_per_s"])), 1
    )[0]
    assert rate == pytest.approx(40.0, rel=1e-3)


def test_nonconvergence_raises(case, model):
    opts = options(method="fixed-point", dt=2e-3, t_end=0.1)
    with pytest.raises(SimulationError) as info:
        simulate(case, opts, model=model, compiler=None)
    msg = str(info.value)
    assert "did not converge at t = 0.002 s (step 1)" in msg, msg
    assert "fixed-point" in msg and "max_iter = 30" in msg
    res = info.value.result
    assert res.steps == 0 and res.t_end == 0.0  # only the initial state is kept


def test_divergence_after_accepted_unconverged_steps(case, model):
    opts = options(method="fixed-point", dt=5e-3, t_end=0.05)
    sim = simulator(case, opts, model=model, compiler=None)
    # the facts, from the rollout itself: step 1 is finite but not converged, step 2 diverges
    out = sim.setup.function(sim.parameters())
    X, _, _, conv = sim.symbolic.rollout(2)(out[-1], 0.0, sim.parameters(), *out[:-1])
    X = np.array(X)
    assert np.abs(X[:, 0]).max() < 1e12 and float(conv[0]) == 0.0
    assert not (np.abs(X[:, 1]).max() < 1e12)
    sim.stop_on_nonconvergence = False
    with pytest.raises(SimulationError) as info:
        sim.run()
    assert "diverged at t = 0.01 s (step 2)" in str(info.value), str(info.value)
    assert info.value.result.steps == 1


def test_divergence_message_names_lateral_w_plane(case, model):
    sim = simulator(case, options(t_end=0.01), model=model, compiler=None)
    rs = sim.system
    i_w = rs.first_lateral[1]
    assert np.abs(rs.rows["v"][:, i_w]).max() == 0 < np.abs(rs.rows["w"][:, i_w]).max()
    x = np.zeros(3 * rs.n)
    x[i_w] = 1e13  # a modal displacement over the divergence limit, w plane only
    msg = sim._describe_divergence(x, 5, sim.parameters())
    assert "lateral displacement" in msg.split("quantities out of range:")[1], msg


#: non-case values of every model parameter of p (docs/uncertainty.md "Where each input
#: enters"): factors on the case's values, the eccentricity in m
MODEL_CHANGES = {
    "bit_rock_a1": 1.2,
    "bit_rock_a2": 0.8,
    "bit_rock_a3": 1.1,
    "bit_rock_a4": 1.3,
    "bit_rock_a5": 0.7,
    "contact_friction": 400.0,  # 0.2 instead of 5e-4: the rubbing torque matters
    "rayleigh_mass": 2.0,
    "rayleigh_stiffness": 0.5,
    "stabilizer_stiffness_factor": 0.25,
}


def test_model_parameters_numpy_reference(case, model):
    """The model parameters of p (a1..a5, friction, eccentricity, Rayleigh, stabilizer) moved
    away from the case's values, in a run with impacts and a random-eccentricity unbalance
    term: CasADi's setup and 300-step rollout against the NumPy reference, which reads the
    same entries of p with its own code (the matrices in NumPy); and the run differs from the
    case's (each entry is read)."""
    rs = reduced_system(
        case,
        model.reduced,
        options(initial_deflection=CONTACT_DEFLECTION, eccentricity_input=True),
    )
    sym = build_functions(rs)
    p0 = rs.default_parameters(case)
    p = p0.copy()
    for name, f in MODEL_CHANGES.items():
        p[P_INDEX[name]] *= f
    p[P_INDEX["eccentricity"]] = 5e-3
    assert p0[P_INDEX["eccentricity"]] == 0.0
    out = sym.setup(p)
    ref = NumpyReference(rs, p)
    K = dense(out[CONSTANTS.index("K")])
    assert rel(K, ref.K) < TOL
    assert rel(dense(out[CONSTANTS.index("C")]), ref.C) < TOL
    x0 = dense(out[-1])
    assert rel(x0, ref.initial_state()) < TOL
    N = 300
    X, lam, its, conv = (np.array(o) for o in sym.rollout(N)(x0, 0.0, p, *out[:-1]))
    Xr, lamr, itsr, convr = ref.run(N, x0=x0)
    assert conv.all() and convr.all()
    n = rs.n
    assert rel(X.T[:, : 2 * n], Xr[:, : 2 * n]) < TOL
    assert rel(lam.ravel(), lamr) < TOL
    # the same run at the case's values differs: each change is seen
    for name in (*MODEL_CHANGES, "eccentricity"):
        q = p.copy()
        q[P_INDEX[name]] = p0[P_INDEX[name]]
        out_q = sym.setup(q)
        Xq = np.array(sym.rollout(N)(dense(out_q[-1]), 0.0, q, *out_q[:-1])[0])
        assert rel(Xq, X) > 1e-9, name
