"""Physics of the reduced nonlinear dynamics (docs/model.md sections 6-7) against references.

References used below, one per test group:

1. the inverted bit-rock law (docs/model.md section 6) at a setpoint where the law is
   velocity-strengthening (WOB < a1 / a2 ~ 60.5 kN): the run settles to its steady state, and
   the first torsional mode decays at the rate the law's slope predicts;
2. the imposed top rotation b^T q = Omega t (docs/model.md section 6), to round-off;
3. the discrete energy balance of Newmark's average-acceleration rule (trapezoidal rule):
   E_{n+1} - E_n = -h v_mid^T C v_mid exactly for a linear system, and the free decay of a
   Rayleigh-damped mode;
4. a lumped torsional pendulum with the same bit-rock law integrated by SciPy (LSODA, rtol
   1e-12), against the FE model of a string built to be that pendulum;
5. the hook-load deviation: WOB = f_c - dW;
6. sanity of the seed case (docs/model.md section 6: lumped severity 0.95 at 100 kN / 100 rpm).

Runs share the compiled rollouts through module-scoped fixtures (the code-generation cache makes
a second simulator with the same step cost a load, not a compile).
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from drillopt.dynamics.forces import bit_rock, steady_rop
from drillopt.dynamics.newmark import CONSTANTS
from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import DynamicsOptions, reduced_system
from drillopt.fe.mesh import DOF
from drillopt.io.case import Basis, Borehole, Damping
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model
from drillopt.reduced.modes import system_matrices

RPM = 2 * math.pi / 60


def _options(**changes) -> DynamicsOptions:
    """Options with every default these tests rely on stated (dt = 1 ms, no lateral
    excitation), so that a change of the library's defaults does not change the tests."""
    base = {"dt": 1e-3, "initial_deflection": 0.0, "eccentricity": 0.0}
    return DynamicsOptions(**(base | changes))


# -- helpers -------------------------------------------------------------------------------------
def _dense(x) -> np.ndarray:
    """A CasADi DM (possibly sparse) as a dense NumPy array."""
    return np.array(x.full()) if hasattr(x, "full") else np.asarray(x, float)


def _constants(sim, p) -> tuple[dict[str, np.ndarray], np.ndarray]:
    out = sim.setup.function(p)
    consts = {nm: _dense(c) for nm, c in zip(CONSTANTS, out[:-1], strict=True)}
    return consts, _dense(out[-1]).ravel()


#: steps per call of the single-column rollout in _roll: a rollout of 500 steps builds in
#: 0.4 s, one of 1000 in 3 s (the energy runs' system: the build time grows faster than the
#: steps)
ROLL_STEPS = 500


def _roll(sim, p, x0, n_chunks: int) -> np.ndarray:
    """States after each step (n_chunks * chunk, 3 n) from a custom x0, by the single-column
    rollout (the kernel's states equal it bit for bit: tests/test_kernel.py), called on
    ROLL_STEPS steps at a time."""
    out = sim.setup.function(p)
    consts = out[:-1]
    x = np.asarray(x0, float)
    h = sim.system.options.dt
    rows = []
    assert sim.chunk % ROLL_STEPS == 0
    roll = sim.symbolic.rollout(ROLL_STEPS)
    for k in range(n_chunks * sim.chunk // ROLL_STEPS):
        X = _dense(roll(x, k * ROLL_STEPS * h, p, *consts)[0]).T
        rows.append(X)
        x = X[-1]
    return np.vstack(rows)


def _energy(Q: np.ndarray, V: np.ndarray, M: np.ndarray, K: np.ndarray) -> np.ndarray:
    """E = 1/2 v^T M v + 1/2 q^T K q per row."""
    return 0.5 * np.einsum("ti,ij,tj->t", V, M, V) + 0.5 * np.einsum("ti,ij,tj->t", Q, K, Q)


def _string_inertia(case) -> tuple[float, float]:
    """Rotational inertia int rho I_p dx (kg m2) and mass int rho A dx (kg) of the steel."""
    J = sum(s.material.density * s.polar_inertia * s.length for s in case.sections)
    m = sum(s.material.density * s.area * s.length for s in case.sections)
    return J, m


def _law_slope(wob: float, omega: float, br) -> float:
    """d t_bit / d w along the quasi-static law (ROP = steady_rop(wob, w)), by central
    differences of the library's own functions; < 0 means the law damps torsion."""
    a1, a2, a3, _, _, e = br

    def torque(w):
        return bit_rock(steady_rop(wob, w, a1, a2, a3, e), w, *br)[1]

    dw = 1e-4
    return (torque(omega + dw) - torque(omega - dw)) / (2 * dw)


def _first_constrained_torsional_mode(rs, red, f_c, u_in):
    """First torsional mode with the top held (b^T q = 0), on the reduced torsional block:
    (omega, psi over the torsional indices, the indices). psi is mass-normalised."""
    idx = [i for i, d in enumerate(red.directions) if d == "torsional"]
    M = red.mass[np.ix_(idx, idx)]
    K = red.stiffness(f_c, u_in)[np.ix_(idx, idx)]
    N = sla.null_space(rs.rows["top_torsion"][idx][None, :])
    lam, W = sla.eigh(N.T @ K @ N, N.T @ M @ N)
    return np.sqrt(lam), N @ W, idx


# -- the seed case -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def seed():
    return load_case("ritto2009")


@pytest.fixture(scope="module")
def seed_model(seed):
    return build_model(seed)


@pytest.fixture(scope="module")
def seed_sim(seed, seed_model):
    # every run of the seed case here keeps the states: only that engine is built (on first
    # use), one kernel for the module's seed runs
    return simulator(seed, _options(t_end=20.0), model=seed_model, compile_rollout=False)


@pytest.fixture(scope="module")
def seed_run(seed_sim):
    return seed_sim.run(keep_states=True)


#: non-stick-slip setpoints (the law is velocity-strengthening below a1 / a2 = 60.5 kN; below
#: about 34.6 kN the law's ROP at 100 rpm is negative, outside its domain)
STEADY_WOB = (40e3, 45e3)
OMEGA = 100 * RPM
#: first-mode amplitude left at the start of the averaging window, fraction of Omega
SETTLE = 1e-4
WINDOW = 10.0


def _settling(seed, seed_model, seed_sim, wob: float) -> dict[str, float]:
    """Physics of the torsional transient from the seed start (docs/model.md section 6).

    The law's slope c = -d t_bit / d w (about a4 |a2 WOB - a1| / Omega^2) damps the first
    top-held torsional mode at sigma = (c psi_bit^2 + psi^T C psi) / 2, psi mass-normalised
    (1 / psi_bit^2 = 480 kg m2, the lumped J of docs/model.md section 6). The seed start leaves the
    first mode with the amplitude |t_bit| / (J omega_1) in bit speed (the twist t_bit / k is
    missing), so it has decayed to SETTLE Omega after ln(A0 / (SETTLE Omega)) / sigma.
    """
    rs, red = seed_sim.system, seed_model.reduced
    a1, a2, a3, _, _, e = rs.bit_rock
    w1, psi, idx = _first_constrained_torsional_mode(rs, red, wob, seed.fluid.inlet_velocity)
    psi1 = psi[:, 0]
    c = -_law_slope(wob, OMEGA, rs.bit_rock)
    C = red.damping(wob, seed.fluid.inlet_velocity)[np.ix_(idx, idx)]
    psi_bit = rs.rows["bit_torsion"][idx] @ psi1
    sigma = 0.5 * (c * psi_bit**2 + psi1 @ C @ psi1)
    rop = steady_rop(wob, OMEGA, a1, a2, a3, e)
    _, t_bit = bit_rock(rop, OMEGA, *rs.bit_rock)
    J1 = 1.0 / psi_bit**2
    a0 = abs(t_bit) / (J1 * w1[0])
    t_settle = math.log(a0 / (SETTLE * OMEGA)) / sigma
    return {
        "sigma": sigma,
        "c": c,
        "J1": J1,
        "omega1": w1[0],
        "psi": psi1,
        "idx": idx,
        "t_end": math.ceil(t_settle + WINDOW),
        "rop": rop,
        "t_bit": t_bit,
        "a0": a0,
    }


@pytest.fixture(scope="module")
def steady_runs(seed, seed_model, seed_sim):
    """Long runs from the seed start at the non-stick-slip setpoints, and their physics."""
    out = {}
    for wob in STEADY_WOB:
        phys = _settling(seed, seed_model, seed_sim, wob)
        opts = _options(t_end=phys["t_end"])
        sim = simulator(seed, opts, model=seed_model, compile_rollout=False)
        res = sim.run(sim.parameters(bit_force=wob), keep_states=True)
        out[wob] = (res, phys, sim)
    return out


@pytest.mark.parametrize("wob", STEADY_WOB)
def test_steady_state_matches_inverted_law(seed, steady_runs, wob):
    """Mean over the last WINDOW seconds against the steady state of the law.

    Expected (all from docs/model.md sections 6-7):
    - ROP = steady_rop(WOB, Omega) within 0.5 % (the brief's bound; the damping terms below
      change the WOB by 9e-6 relative, far inside it);
    - mean bit speed = Omega within 1e-4: the twist is bounded, so the mean speed over T differs
      from Omega by (twist change) / T, and the residual first-mode amplitude SETTLE Omega over
      omega_1 ~ 1.47 rad/s and T = 10 s gives below 1e-5 Omega;
    - torque-on-bit = t_bit(ROP, Omega) of the law within 1e-3 (a 0.5 % ROP error moves t_bit by
      0.5 % times the ROP term's share of t_bit, 15 %);
    - top-drive torque = -t_bit + (alpha_R J + c_2) Omega: the string turns rigidly at Omega in
      the steady state, the stiffness part of the Rayleigh damping does no work on a rigid
      rotation, but its mass part alpha_R M does (J = int rho I_p dx = 608.5 kg m2, so 64 N m,
      3.6 % of the torque); within 1e-3 relative (the slowly decaying second torsional mode
      leaves ~0.4 N m in a 10 s mean at 80-100 s, converging to 0.01 N m by 300 s; the
      multiplier has no step-to-step alternation, see the test below);
    - WOB = f_c - (alpha_R m + c_1) ROP for the same reason on the axial rigid motion (0.35 N);
      within 1e-6 relative (0.04 N: the WOB moves by 1 / (a2 Z^2) times the ROP ripple).
    """
    res, phys, _ = steady_runs[wob]
    br = seed.bit_rock
    a1, a2, a3, e = br.a1, br.a2, br.a3, br.regularisation
    t = res.time
    win = t >= t[-1] - WINDOW
    rop = res["rop"][win].mean()
    w_bit = res["bit_speed"][win].mean()
    wob_mean = -res["force_on_bit"][win].mean()
    tob = res["torque_on_bit"][win].mean()
    top = res["top_drive_torque"][win].mean()
    rop_law = steady_rop(wob, OMEGA, a1, a2, a3, e)
    _, t_law = bit_rock(rop_law, OMEGA, br.a1, br.a2, br.a3, br.a4, br.a5, e)
    J, m = _string_inertia(seed)
    damp = seed.damping
    top_expected = -t_law + (damp.rayleigh_mass * J + damp.rigid_torsional) * OMEGA
    wob_expected = wob - (damp.rayleigh_mass * m + damp.rigid_axial) * rop_law
    print(
        f"\nWOB {wob / 1e3:.0f} kN, t_end {t[-1]:.0f} s: ROP {rop:.6e} vs law {rop_law:.6e} "
        f"({rop / rop_law - 1:+.2e}); bit speed {w_bit / OMEGA - 1:+.2e}; TOB {tob:.3f} vs "
        f"{t_law:.3f} ({tob / t_law - 1:+.2e}); top {top:.3f} vs {top_expected:.3f} "
        f"({top / top_expected - 1:+.2e}; damping part {top_expected + t_law:.2f} N m); "
        f"WOB {wob_mean:.4f} vs {wob_expected:.4f} ({wob_mean / wob_expected - 1:+.2e})"
    )
    assert rop == pytest.approx(rop_law, rel=5e-3)
    assert w_bit == pytest.approx(OMEGA, rel=1e-4)
    assert tob == pytest.approx(t_law, rel=1e-3)
    assert top == pytest.approx(top_expected, rel=1e-3)
    assert wob_mean == pytest.approx(wob_expected, rel=1e-6)
    # settled: inside the law's domain (the transient's first dips of bit speed may briefly
    # give ROP < 0 at 40 kN, where the steady ROP is only 2.9e-4 m/s)
    assert res["rop"][win].min() > 0
    assert res["converged"].all()


@pytest.mark.parametrize("wob", STEADY_WOB)
def test_first_torsional_mode_decays_at_the_laws_rate(steady_runs, wob):
    """The energy of the first top-held torsional mode, E1 = (eta'^2 + omega_1^2 eta^2) / 2
    with eta = psi^T M (q - q_rigid - q_end), decays as exp(-2 sigma t) with sigma from the law's
    slope (see _settling). Fitted over 10-50 s; within 1 %: the finite amplitude (6 % of Omega at
    10 s) changes the cycle-averaged slope of t ~ 1 / w by (3/4) (A / Omega)^2 < 0.3 %, and the
    non-proportional bit damping couples the modes at O(zeta^2), 1e-4 here."""
    res, phys, sim = steady_runs[wob]
    rs = sim.system
    idx, psi, w1 = phys["idx"], phys["psi"], phys["omega1"]
    M = rs.reduced.mass[np.ix_(idx, idx)]
    Q, V = res["q"][:, idx], res["v"][:, idx]
    j = idx.index(rs.rigid_torsional)
    e_r = np.zeros(len(idx))
    e_r[j] = 1.0 / rs.rows["top_torsion"][idx][j]
    t = res.time
    Qd = Q - np.outer(OMEGA * t, e_r)
    eta = Qd @ M @ psi
    eta -= eta[-1]
    eta_dot = (V - OMEGA * e_r) @ M @ psi
    E1 = 0.5 * (eta_dot**2 + w1**2 * eta**2)
    sel = (t >= 10.0) & (t <= 50.0)
    sigma = -0.5 * np.polyfit(t[sel], np.log(E1[sel]), 1)[0]
    br = sim.case.bit_rock
    formula = br.a4 * abs(br.a2 * wob - br.a1) / OMEGA**2
    print(
        f"\nWOB {wob / 1e3:.0f} kN: sigma measured {sigma:.5f} 1/s, predicted {phys['sigma']:.5f} "
        f"({sigma / phys['sigma'] - 1:+.2e}); slope c = {phys['c']:.2f} N m s (formula with Z = 1: "
        f"{formula:.2f}); J_1 = {phys['J1']:.1f} kg m2, omega_1 = {w1:.4f} rad/s; run "
        f"{phys['t_end']} s"
    )
    assert sigma == pytest.approx(phys["sigma"], rel=1e-2)
    # docs/model.md section 6: the lumped pendulum has J about 480 kg m2
    assert phys["J1"] == pytest.approx(480.0, rel=1e-2)


def test_top_rotation_constraint_holds_to_round_off(seed_sim, seed_run):
    """b^T q(t) = Omega t at every step. Each step imposes the constraint anew at t_{n+1}
    (the bordered solve uses Omega t_{n+1} - b^T q~), so the error does not accumulate: it is
    round-off of |b| |q| ~ Omega t ~ 200 rad, i.e. a few 1e-14 relative; bound 1e-12 relative
    to Omega t_end.

    The velocity b^T v is not constrained: Newmark's q_{n+1} - q_n = h (v_n + v_{n+1}) / 2 gives
    e_{n+1} = -e_n + 2 (b^T q_{n+1} - b^T q_n - Omega h) / h for e = b^T v - Omega, a
    sign-alternating error driven by the constraint's round-off divided by h (undamped, so it
    random-walks): checked as that identity, and against the random-walk bound
    3 sqrt(N) 4 max|b^T q - Omega t| / h.
    """
    rs = seed_sim.system
    h = rs.options.dt
    b = rs.rows["top_torsion"]
    omega = seed_run.attrs["rotary_speed_rad_per_s"]
    t = seed_run.time
    err = np.abs(seed_run["q"] @ b - omega * t)
    e_v = seed_run["v"] @ b - omega
    n = t.size - 1
    print(
        f"\nmax |b^T q - Omega t| = {err.max():.3e} rad (Omega t_end = {omega * t[-1]:.1f} rad);"
        f" max |b^T v - Omega| = {np.abs(e_v).max():.2e} rad/s, alternating"
    )
    assert n == seed_sim.system.options.n_steps
    assert err.max() <= 1e-12 * omega * t[-1]
    assert np.abs(e_v[1:] + e_v[:-1]).max() <= 4 * err.max() / h + 1e-13
    assert np.abs(e_v).max() <= 3 * math.sqrt(n) * 4 * err.max() / h


def test_top_drive_torque_has_no_step_to_step_alternation(steady_runs):
    """In the settled 40 kN run, the top-drive torque is smooth: its Nyquist component
    |l_{n+1} - 2 l_n + l_{n-1}| / 4 of a physical oscillation of frequency f is (2 pi f h)^2 / 4
    of its amplitude (< 1e-2 for the basis' highest torsional mode, 10 Hz, on a residual ripple
    of ~1 N m). Bound: 1e-3 of the mean torque (1.8 N m)."""
    res, _, _ = steady_runs[STEADY_WOB[0]]
    lam = res["top_drive_torque"]
    t = res.time
    win = t >= t[-1] - WINDOW
    lw = lam[win]
    alt = np.abs(lw[2:] - 2 * lw[1:-1] + lw[:-2]) / 4
    print(
        f"\ntop-drive torque: mean {lw.mean():.2f} N m, step-to-step alternation up to "
        f"{alt.max():.2f} N m over the last {WINDOW:.0f} s of {t[-1]:.0f} s"
    )
    assert alt.max() <= 1e-3 * abs(lw.mean())


# -- energy ----------------------------------------------------------------------------------
#: energy runs: no flow (the fluid's damping and Coriolis terms vanish, C is symmetric), no
#: rotation, bit off bottom, no contact; dt = 10 ms (energy conservation of the trapezoidal rule
#: does not depend on the step; the first lateral mode has omega h = 6.4e-4)
ENERGY_DT = 1e-2
ENERGY_T = 100.0
DEFLECTION = 0.01


@pytest.fixture(scope="module")
def energy_case(seed):
    return seed.with_operating_point(inlet_velocity=0.0)


@pytest.fixture(scope="module")
def energy_model(energy_case):
    return build_model(energy_case)


def _energy_sim(case, model, damping: bool):
    opts = _options(
        dt=ENERGY_DT,
        t_end=ENERGY_T,
        bit_rock=False,
        contact=False,
        damping=damping,
        initial_deflection=DEFLECTION,
    )
    # the runs keep the states (the engine is built on first use); the custom starts go
    # through the single-column rollout (_roll). On CasADi's virtual machine: a run of these
    # 10 000 steps takes 0.6 s there, where compiling its kernel took 4 to 7 s (the compiled
    # kernel gives the same bits: tests/test_dynamics_consistency.py)
    return simulator(case, opts, model=model, compiler=None, compile_rollout=False)


@pytest.fixture(scope="module")
def free_sim(energy_case, energy_model):
    return _energy_sim(energy_case, energy_model, damping=False)


@pytest.fixture(scope="module")
def damped_sim(energy_case, energy_model):
    return _energy_sim(energy_case, energy_model, damping=True)


def _energy_p(sim):
    return sim.parameters(rotary_speed=0.0, inlet_velocity=0.0)


def _disturbed_start(sim, p, seed_value: int = 1) -> np.ndarray:
    """x0 = (q0, v0, a0) with every mode excited: random q0, v0 orthogonal to b (top held at
    rest), a0 from the equations with b^T a0 = 0 (no nonlinear force: bit off, no contact)."""
    rs = sim.system
    n = rs.n
    consts, _ = _constants(sim, p)
    M, K, C = rs.reduced.mass, consts["K"], consts["C"]
    b = rs.rows["top_torsion"]
    rng = np.random.default_rng(seed_value)
    omega = np.sqrt(np.maximum(np.diag(K) / np.diag(M), 1e-2))
    q0 = rng.standard_normal(n) * 1e-2 / omega
    v0 = rng.standard_normal(n) * 1e-2
    q0 -= b * (b @ q0) / (b @ b)
    v0 -= b * (b @ v0) / (b @ b)
    A = np.block([[M, -b[:, None]], [b[None, :], np.zeros((1, 1))]])
    a0 = np.linalg.solve(A, np.concatenate([-C @ v0 - K @ q0, [0.0]]))[:n]
    return np.concatenate([q0, v0, a0])


def test_free_vibration_conserves_energy(free_sim):
    """Undamped, linear, top held at rest: the trapezoidal rule conserves
    E = 1/2 v^T M v + 1/2 q^T K q exactly (q_{n+1} - q_n = h v_mid, so E_{n+1} - E_n =
    h v_mid^T (f_mid + b lambda_mid) = 0 with f = 0 and b^T v_mid = 0). Relative drift over
    10 000 steps: round-off, bound 1e-11 (1e4 steps times a few eps per step; measured ~1e-13).
    Both the API's start (initial lateral deflection) and a custom start exciting every mode,
    axial and torsional included, through the single-column rollout."""
    sim = free_sim
    rs = sim.system
    n = rs.n
    p = _energy_p(sim)
    consts, _ = _constants(sim, p)
    M, K = rs.reduced.mass, consts["K"]
    assert np.abs(consts["C"]).max() == 0.0
    # (a) the API: initial deflection in the first lateral mode of each plane
    res = sim.run(p, keep_states=True)
    E = _energy(res["q"], res["v"], M, K)
    drift_a = np.abs(E / E[0] - 1).max()
    for plane in ("v", "w"):
        assert np.abs(rs.rows[plane] @ res["q"][0]).max() == pytest.approx(DEFLECTION, rel=1e-12)
    # (b) every mode excited, from a custom x0
    x0 = _disturbed_start(sim, p)
    X = _roll(sim, p, x0, sim.system.options.n_steps // sim.chunk)
    X = np.vstack([x0, X])
    E = _energy(X[:, :n], X[:, n : 2 * n], M, K)
    drift_b = np.abs(E / E[0] - 1).max()
    shares = {
        k: 0.5 * np.sum(x0[n : 2 * n][np.array(rs.reduced.directions) == k] ** 2)
        for k in ("axial", "torsional", "lateral")
    }
    print(
        f"\nfree vibration: relative energy drift {drift_a:.2e} (lateral deflection, "
        f"{X.shape[0] - 1} steps), {drift_b:.2e} (every mode; kinetic shares {shares})"
    )
    assert drift_a <= 1e-11
    assert drift_b <= 1e-11
    assert all(v > 0 for v in shares.values())


def test_damped_energy_balance_every_step(damped_sim):
    """With Rayleigh damping (and c_1, c_2) and the same custom start, the discrete balance
    E_{n+1} - E_n = -h v_mid^T C v_mid holds at every step (exact for the trapezoidal rule with
    C symmetric, here without flow), so E decreases at every step; residual relative to E_0 at
    round-off, bound 1e-13 per step (measured 2e-15)."""
    sim = damped_sim
    rs = sim.system
    n = rs.n
    h = rs.options.dt
    p = _energy_p(sim)
    consts, _ = _constants(sim, p)
    M, K, C = rs.reduced.mass, consts["K"], consts["C"]
    assert np.abs(C - C.T).max() <= 1e-14 * np.abs(C).max()
    x0 = _disturbed_start(sim, p)
    X = np.vstack([x0, _roll(sim, p, x0, 5)])
    Q, V = X[:, :n], X[:, n : 2 * n]
    E = _energy(Q, V, M, K)
    vm = 0.5 * (V[1:] + V[:-1])
    dissipated = h * np.einsum("ti,ij,tj->t", vm, C, vm)
    residual = np.abs(np.diff(E) + dissipated) / E[0]
    print(
        f"\ndamped: max |dE + h v C v| / E0 = {residual.max():.2e}; max step dE / E0 = "
        f"{(np.diff(E) / E[0]).max():.2e}; E(end) / E0 = {E[-1] / E[0]:.6f}"
    )
    assert residual.max() <= 1e-13
    assert np.all(np.diff(E) <= 1e-13 * E[0])
    assert E[-1] < E[0]


def test_damped_first_lateral_mode_decays_as_rayleigh(damped_sim):
    """Initial deflection in the first lateral mode (both planes), Rayleigh damping: the mode is
    a damped oscillator with omega^2 = K_ii / M_ii and 2 zeta omega = C_ii / M_ii = alpha_R +
    beta_R omega^2 (no flow, C_f = 0). Its energy is exactly E0 e^{-2 zeta omega t} times a
    bracket of period pi / omega_d, so E(k pi / omega_d) / E0 = exp(-2 zeta omega k pi /
    omega_d), and the whole E(t) follows the closed-form solution. Newmark's period and damping
    errors are O((omega h)^2 / 12) = 3e-8 for this mode: bound 1e-6 relative to E0."""
    sim = damped_sim
    rs = sim.system
    p = _energy_p(sim)
    consts, _ = _constants(sim, p)
    M, K, C = rs.reduced.mass, consts["K"], consts["C"]
    res = sim.run(p, keep_states=True)
    Q, V, t = res["q"], res["v"], res.time
    E = _energy(Q, V, M, K)
    assert np.all(np.diff(E) <= 1e-13 * E[0])
    lat = list(rs.first_lateral)
    assert len(lat) == 2
    i = lat[0]
    omega = math.sqrt(K[i, i] / M[i, i])
    sigma = 0.5 * C[i, i] / M[i, i]
    damp = sim.case.damping
    zeta = sigma / omega
    assert zeta == pytest.approx(
        damp.rayleigh_mass / (2 * omega) + damp.rayleigh_stiffness * omega / 2, rel=1e-9
    )
    wd = omega * math.sqrt(1 - zeta**2)
    # closed form for each excited mode (q0, v0 = 0), mass-normalised by M_ii
    E_exact = np.zeros_like(t)
    for j in lat:
        q0 = Q[0, j]
        env = np.exp(-sigma * t)
        q = q0 * env * (np.cos(wd * t) + sigma / wd * np.sin(wd * t))
        qd = -q0 * env * (omega**2 / wd) * np.sin(wd * t)
        E_exact += 0.5 * M[j, j] * (qd**2 + omega**2 * q**2)
    err = np.abs(E - E_exact).max() / E[0]
    k_half = int(t[-1] * wd / math.pi)
    ratios = []
    for k in range(1, k_half + 1):
        tk = k * math.pi / wd
        Ek = np.interp(tk, t, E)  # E is smooth at 100 points per second
        ratios.append((Ek / E[0], math.exp(-2 * zeta * omega * tk)))
    print(
        f"\nfirst lateral mode: f = {omega / 2 / math.pi:.5f} Hz, zeta = {zeta:.5f}; "
        f"max |E - E_exact| / E0 = {err:.2e}; E(k pi / omega_d) / E0 vs exp(-2 zeta omega t):"
        f" {ratios}"
    )
    assert err <= 1e-6
    assert k_half >= 2
    for got, want in ratios:
        # linear interpolation of E between samples 10 ms apart: relative curvature error
        # (h omega)^2 / 8 ~ 1e-7 at the extremum of the bracket
        assert got == pytest.approx(want, rel=1e-6)


# -- lumped torsional pendulum ---------------------------------------------------------------
#: the pendulum: a 1400 m "spring" (drill-pipe section, k = G I_p / L = 1020 N m/rad) with the
#: steel density times SPRING_DENSITY, over a 2 m "inertia" with J = 480 kg m2 and m = 15.3 t
#: (docs/model.md section 6's lumped J; m g ~ 150 kN keeps the spring in tension at 100 kN on the
#: bit), 100 times stiffer (E), no fluid, no damping, no contact, no stabilizer; basis:
#: 2 rigid + 0 axial + PENDULUM_TORSIONAL torsional modes (the spring's 4 elements give 4
#: elastic torsional modes below the inertia's own, at 370 and 740 Hz, which the lumped model
#: does not have: leaving them out keeps the comparison about the pendulum).
SPRING_DENSITY = 1e-3
PENDULUM_TORSIONAL = 4
PENDULUM_T = 20.0
PENDULUM_J = 480.0
PENDULUM_M = 15300.0
STICK_SLIP_WOB, SMOOTH_WOB = 100e3, 45e3


def pendulum_case(
    seed, spring_density: float = SPRING_DENSITY, torsional: int = PENDULUM_TORSIONAL
):
    pipe, collar = seed.sections
    steel = pipe.material
    spring = dc.replace(
        pipe,
        name="spring",
        elements=4,
        material=dc.replace(steel, density=steel.density * spring_density),
    )
    d_i = 0.2
    d_o = math.sqrt(8 * PENDULUM_J / PENDULUM_M - d_i**2)  # J / m = (D_o^2 + D_i^2) / 8
    length = 2.0
    area = math.pi / 4 * (d_o**2 - d_i**2)
    inertia = dc.replace(
        collar,
        name="inertia",
        length=length,
        outer_diameter=d_o,
        inner_diameter=d_i,
        elements=2,
        material=dc.replace(
            steel, density=PENDULUM_M / (area * length), youngs_modulus=100 * steel.youngs_modulus
        ),
    )
    return seed.replace(
        sections=(spring, inertia),
        stabilizers=(),
        borehole=Borehole(2 * d_o),
        fluid=dc.replace(seed.fluid, density=1e-9, inlet_velocity=0.0),
        damping=Damping(0.0, 0.0, 0.0, 0.0),
        basis=Basis(axial=0, torsional=torsional, lateral=0, rigid=2),
    )


def lumped_parameters(case, wob: float, corrected: bool) -> tuple[float, float, float]:
    """(k, J, m) of the pendulum. Plain: k = G I_p / L_spring, J = rho I_p L of the inertia,
    m = the whole mass (the axial basis is the rigid mode only: m u'' = f_bit + f_c exactly).
    Corrected: + the spring's own inertia J_s / 3 (Rayleigh, linear twist) and + the tension's
    torsional geometric stiffness int N_eff (I_p / A) dx / L^2 (docs/model.md section 3's K_g term;
    N_eff = m_inertia g - f_c + rho A g (L - x) in the spring)."""
    spring, inertia = case.sections
    g = case.gravity
    k = spring.material.shear_modulus * spring.polar_inertia / spring.length
    J = inertia.material.density * inertia.polar_inertia * inertia.length
    m1 = spring.material.density * spring.area * spring.length
    m2 = inertia.material.density * inertia.area * inertia.length
    if corrected:
        k += spring.polar_inertia / spring.area / spring.length * (m2 * g - wob + m1 * g / 2)
        J += spring.material.density * spring.polar_inertia * spring.length / 3
    return k, J, m1 + m2


def lumped_bit_speed(case, wob: float, omega: float, t: np.ndarray, corrected: bool):
    """J th'' = k (Omega t - th) + t_bit(rop, th'), m rop' = f_bit(rop, th') + f_c, from the seed
    start (th = 0, th' = Omega, rop = steady_rop(f_c, Omega)); LSODA (the axial equation is
    stiff: 1 / (a2 Z^2 m) ~ 1e3 1/s; LSODA switches to its stiff method), rtol 1e-12. Against
    Radau at rtol 1e-12 (3.3 s a solve in stick-slip, against 0.44 s): bit speeds within
    9e-10 Omega (stick-slip) and 2.4e-9 Omega (smooth), measured on every variant below, far
    below the 2e-6 Omega of the closest comparison."""
    br = case.bit_rock
    law = (br.a1, br.a2, br.a3, br.a4, br.a5, br.regularisation)
    k, J, m = lumped_parameters(case, wob, corrected)
    t = np.ascontiguousarray(t, float)
    return _lumped_solution(k, J, m, law, wob, omega, t.tobytes()).copy()


@functools.cache
def _lumped_solution(k, J, m, law, wob, omega, t_bytes) -> np.ndarray:
    """The lumped pendulum's bit speed at the times ``t_bytes`` (lumped_bit_speed): solved once
    per set of lumped parameters (the variants of the FE pendulum that differ only in their
    basis have the same lumped model)."""
    t = np.frombuffer(t_bytes)

    def rhs(time, y):
        th, w, rop = y
        f_bit, t_bit = bit_rock(rop, w, *law)
        return [w, (k * (omega * time - th) + t_bit) / J, (f_bit + wob) / m]

    a1, a2, a3, _, _, e = law
    rop0 = steady_rop(wob, omega, a1, a2, a3, e)
    sol = solve_ivp(
        rhs,
        (t[0], t[-1]),
        [0.0, omega, rop0],
        method="LSODA",
        t_eval=t,
        rtol=1e-12,
        atol=[1e-12, 1e-10, 1e-14],
    )
    assert sol.success
    return sol.y[1]


@pytest.fixture(scope="module")
def pendulum(seed):
    """Pendulum variants: FE model, simulator and FE runs at both setpoints."""
    out = {}
    opts = _options(t_end=PENDULUM_T, contact=False)
    for key, kw in {
        "base": {},
        "heavy_spring": {"spring_density": 10 * SPRING_DENSITY},
        "truncated": {"torsional": PENDULUM_TORSIONAL - 1},
    }.items():
        case = pendulum_case(seed, **kw)
        model = build_model(case)
        sim = simulator(case, opts, model=model)
        runs = {
            wob: sim.run(sim.parameters(bit_force=wob, rotary_speed=OMEGA, inlet_velocity=0.0))
            for wob in (STICK_SLIP_WOB, SMOOTH_WOB)
        }
        out[key] = (case, model, sim, runs)
    return out


def test_pendulum_frequency_matches_top_held_fe(pendulum):
    """sqrt(k / J) against the FE first torsional frequency with the top held (reduced
    torsional block, b^T q = 0). The plain lumped model neglects k_g / k = 1.1e-4 (tension) and
    J_s / (3 J) = 1.3e-4 (spring inertia), so |f / f_lumped - 1| <= (k_g / k + J_s / (3 J)) / 2;
    with both corrections the residual is O((J_s / J)^2) and the inertia's own compliance
    (k / k_inertia = 6e-8): bound 1e-6. With one torsional mode fewer the free-top basis can no
    longer represent the linear twist of the top-held spring: the frequency is too high."""
    rows = {}
    for key in ("base", "heavy_spring", "truncated"):
        case, model, sim, _ = pendulum[key]
        w, _, _ = _first_constrained_torsional_mode(sim.system, model.reduced, STICK_SLIP_WOB, 0.0)
        k, J, _ = lumped_parameters(case, STICK_SLIP_WOB, corrected=False)
        kc, Jc, _ = lumped_parameters(case, STICK_SLIP_WOB, corrected=True)
        bound = 0.5 * ((kc - k) / k + (Jc - J) / J)
        rows[key] = (w[0] / math.sqrt(k / J) - 1, w[0] / math.sqrt(kc / Jc) - 1, bound)
    print(f"\nf_FE / f_lumped - 1 (plain, corrected, plain bound): {rows}")
    case, *_ = pendulum["base"]
    k, J, _ = lumped_parameters(case, STICK_SLIP_WOB, corrected=False)
    assert math.sqrt(k / J) / (2 * math.pi) == pytest.approx(0.232, abs=1e-3)
    for key in ("base", "heavy_spring"):
        plain, corr, bound = rows[key]
        assert abs(plain) <= bound
        assert abs(corr) <= 1e-6
    # more torsional modes, better top-held frequency (Rayleigh-Ritz: from above)
    assert rows["truncated"][1] > 1e-3 > abs(rows["base"][1])


def test_seed_basis_top_held_torsional_frequency(seed):
    """The same effect on the seed: the basis holds free-top torsional modes and the top
    rotation is imposed on it, so the top-held modes are Rayleigh-Ritz approximations from a
    subspace that lacks the static twist under a top torque. Against the full FE model with the
    top node's rotation removed: the first top-held frequency is too high, by 1.2 % with the
    seed's 10 torsional modes (0.2344 vs 0.2315 Hz), and the error shrinks with more modes
    (0.5 % with 20)."""
    f_c, u_in = seed.operating_point.bit_force, seed.fluid.inlet_velocity
    errors = []
    for n_t in (10, 20):
        case = seed.replace(basis=dc.replace(seed.basis, torsional=n_t))
        model = build_model(case)
        K, M = system_matrices(model.fe, f_c, u_in)
        tx = model.fe.mesh.dofs(DOF.TX)[1:]
        lam = sla.eigh(
            K[tx][:, tx].toarray(),
            M[tx][:, tx].toarray(),
            eigvals_only=True,
            subset_by_index=[0, 0],
        )
        rs = reduced_system(case, model.reduced, _options())
        w, _, _ = _first_constrained_torsional_mode(rs, model.reduced, f_c, u_in)
        errors.append(w[0] / math.sqrt(lam[0]) - 1)
    print(
        f"\nseed, first top-held torsional frequency, reduced / full FE - 1: 10 modes "
        f"{errors[0]:.2e}, 20 modes {errors[1]:.2e} (full FE "
        f"{math.sqrt(lam[0]) / 2 / math.pi:.4f} Hz)"
    )
    assert 0 < errors[1] < errors[0] < 2e-2


@pytest.mark.parametrize("wob", [STICK_SLIP_WOB, SMOOTH_WOB])
def test_pendulum_time_series_matches_lumped_model(pendulum, wob):
    """Bit speed of the FE run against the lumped pendulum over 20 s (4.6 torsional periods),
    max |w_FE - w_lumped| / Omega.

    - Corrected lumped model (k + k_g, J + J_s / 3): what remains is Newmark's O(h^2) error
      (measured 1.8e-5 / 5.0e-6 / 1.7e-6 in stick-slip at dt = 2e-3 / 1e-3 / 5e-4): bound
      2e-5 in stick-slip and 2e-6 in the smooth regime (measured 4.6e-7).
    - Plain lumped model (k = G I_p / L, J of the inertia): the neglected corrections shift
      the frequency by delta (the FE eigenvalue above), which shifts the waveform in time by
      delta t; the error is at most max |w'| delta t_end (plus the corrected model's bound).
    - Heavier spring (10x) or one torsional mode fewer: the error grows (it is the spring's
      inertia and the basis that the plain comparison measures).
    """
    errs = {}
    for key in ("base", "heavy_spring", "truncated"):
        case, _, _, runs = pendulum[key]
        t = runs[wob].time
        for corrected in (False, True):
            w_l = lumped_bit_speed(case, wob, OMEGA, t, corrected)
            errs[key, corrected] = np.abs(runs[wob]["bit_speed"] - w_l).max() / OMEGA
    case, model, sim, runs = pendulum["base"]
    res = runs[wob]
    t = res.time
    w_l = lumped_bit_speed(case, wob, OMEGA, t, corrected=False)
    w_dot_max = np.abs(np.gradient(w_l, t)).max()
    w, _, _ = _first_constrained_torsional_mode(sim.system, model.reduced, wob, 0.0)
    k, J, _ = lumped_parameters(case, wob, corrected=False)
    delta = abs(w[0] / math.sqrt(k / J) - 1)
    sev_fe = np.ptp(res["bit_speed"]) / (2 * OMEGA)
    sev_l = np.ptp(w_l) / (2 * OMEGA)
    corrected_tol = 2e-5 if wob == STICK_SLIP_WOB else 2e-6
    plain_tol = w_dot_max * delta * PENDULUM_T / OMEGA + corrected_tol
    print(
        f"\nWOB {wob / 1e3:.0f} kN: severity FE {sev_fe:.4f}, lumped {sev_l:.4f}; "
        f"errors / Omega {[(k, f'{v:.2e}') for k, v in errs.items()]}; plain bound "
        f"{plain_tol:.2e} (max |w'| = {w_dot_max:.2f} rad/s2, delta = {delta:.2e})"
    )
    assert errs["base", True] <= corrected_tol
    assert errs["base", False] <= plain_tol
    assert errs["heavy_spring", False] > 3 * errs["base", False]
    assert errs["truncated", True] > 10 * errs["base", True]
    assert errs["truncated", False] > errs["base", False]
    if wob == STICK_SLIP_WOB:
        # docs/model.md section 6: severity near 0.95 at 100 kN / 100 rpm from the seed start
        assert 0.9 < sev_l < 1.0
        assert sev_fe == pytest.approx(sev_l, abs=1e-3)


# -- hook load ---------------------------------------------------------------------------------
def test_hook_load_deviation_lifts_the_string(seed, seed_model, steady_runs):
    """f_c = 50 kN with dW = +10 kN on the hook: the steady WOB is f_c - dW = 40 kN within
    0.5 %, and the ROP is the law's at 40 kN (the same run length as the 40 kN run)."""
    dw = 10e3
    f_c = STEADY_WOB[0] + dw
    _, phys, sim = steady_runs[STEADY_WOB[0]]
    # the states kept, as in the module's other seed runs: the same engine and kernel
    res = sim.run(sim.parameters(bit_force=f_c, hook_load_deviation=dw), keep_states=True)
    br = seed.bit_rock
    win = res.time >= res.time[-1] - WINDOW
    wob = -res["force_on_bit"][win].mean()
    rop = res["rop"][win].mean()
    rop_law = steady_rop(f_c - dw, OMEGA, br.a1, br.a2, br.a3, br.regularisation)
    print(
        f"\nhook-load deviation {dw:.0f} N at f_c {f_c:.0f} N: WOB {wob:.3f} N "
        f"({wob / (f_c - dw) - 1:+.2e}), ROP {rop / rop_law - 1:+.2e} vs the law"
    )
    assert wob == pytest.approx(f_c - dw, rel=5e-3)
    assert rop == pytest.approx(rop_law, rel=5e-3)
    assert res.attrs["hook_load_deviation_n"] == dw
    assert np.all(res["hook_load"] == pytest.approx(seed.hook_load.maximum - f_c + dw))


# -- seed sanity -----------------------------------------------------------------------------
def test_seed_run_sanity(seed_sim, seed_run):
    """Seed case, 20 s from the seed start at dt = 1 ms: stick-slip severity 0.8-1.1 (lumped
    pendulum 0.95, docs/model.md section 6; the FE pipe adds inertia and modes), mean WOB within
    1 % of 100 kN, ROP never negative, every step converged within max_iter."""
    met = seed_run.metrics()
    opts = seed_sim.system.options
    print(f"\nseed: {met}")
    assert 0.8 <= met["stick_slip_severity"] <= 1.1
    assert met["mean_wob_n"] == pytest.approx(100e3, rel=1e-2)
    assert met["negative_rop_fraction"] == 0.0
    assert seed_run["rop"].min() >= 0
    assert met["max_iterations"] <= opts.max_iter
    assert seed_run["converged"].all()
    assert seed_run.attrs["backend"] in ("compiled", "vm")
