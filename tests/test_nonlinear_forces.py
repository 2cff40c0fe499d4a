"""The full nonlinear forces f_ke, f_se (drillopt.fe.nonlinear; docs/model.md sections 2, 7).

- the CasADi energies equal the brute-force NumPy energies (displacement field -> complex-step
  grad p -> Green-Lagrange -> polar quadrature of the section), to round-off;
- the CasADi forces equal finite differences of the NumPy energies (strain: gradient; kinetic:
  Lagrange's equations, a step study);
- their linear parts vanish at rest and, with the consistent kinematics, at any rigid spin (the
  only linear term left about the spin is the skew gyroscopic matrix); the seed's literal
  kinematics leaves a spurious stiffness there and is not invariant under rigid rotations;
- a spinning uniform shaft's forward / backward whirl frequencies against the closed form.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from drillopt.fe import nonlinear_reference as ref
from drillopt.fe.assembly import assemble
from drillopt.fe.mesh import DOF, NDOF_NODE
from drillopt.fe.nonlinear import nonlinear_data, nonlinear_functions
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model
from tests.test_fe_analytic import tube_case

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def seed():
    case = load_case("ritto2009")
    model = build_model(case)
    data = {
        k: nonlinear_data(case, model.reduced.phi, kinematics=k) for k in ("consistent", "seed")
    }
    funs = {k: nonlinear_functions(d) for k, d in data.items()}
    return case, model, data, funs


def _mode_index(model, type_, direction=None):
    red = model.reduced
    for i, (t, d) in enumerate(zip(red.types, red.directions, strict=True)):
        if t == type_ and (direction is None or d == direction):
            return i
    raise LookupError(type_)


def _physical_state(model, rng, spin_angle=3.0):
    """A deflected (~2 cm), twisted (~1 rad), stretched, spun state and velocities of the
    reduced model (modal coordinates), with every mode type excited."""
    red = model.reduced
    n = red.n_modes
    phi = red.phi
    q = np.zeros(n)
    for i, t in enumerate(red.types):
        col = phi[:, i]
        if t == "lateral":
            amp = 0.02 / np.abs(np.concatenate([col[DOF.V :: 6], col[DOF.W :: 6]])).max()
        elif t == "torsional":
            amp = 1.0 / np.abs(col[DOF.TX :: 6]).max()
        elif t == "axial":
            amp = 0.01 / np.abs(col[DOF.U :: 6]).max()
        else:
            amp = 0.0
        q[i] = amp * rng.uniform(-1, 1)
    rt = _mode_index(model, "rigid", "torsional")
    q[rt] = spin_angle / phi[DOF.TX, rt]
    v = 2.0 * rng.standard_normal(n) * np.abs(q)  # modal speeds ~ amplitude x 2 rad/s
    v[rt] = 10.5 / phi[DOF.TX, rt]
    a = rng.standard_normal(n)
    return q, v, a


# -- energies against the brute-force reference ----------------------------------------------
@pytest.mark.parametrize("kinematics", ["consistent", "seed"])
def test_energies_equal_bruteforce_reference(seed, kinematics):
    case, model, _, funs = seed
    phi = model.reduced.phi
    rng = np.random.default_rng(11)
    q, v, _ = _physical_state(model, rng)
    qf, vf = phi @ q, phi @ v
    U = ref.strain_energy(case, qf, kinematics=kinematics)
    U2 = 0.5 * qf @ (model.fe.K @ qf)
    T = ref.kinetic_energy(case, qf, vf, kinematics=kinematics)
    T2 = 0.5 * vf @ (model.fe.M @ vf)
    T_h, U_h = (float(x) for x in funs[kinematics].energy(q, v))
    # the non-quadratic energies are a small part of the total; the reference's difference
    # U - U_2 loses the digits of U: compare to that round-off bound
    assert abs(U_h) > 1e-6 * U  # they are exercised
    assert abs(T_h) > 1e-9 * T
    assert abs(U_h - (U - U2)) <= 1e3 * EPS * U
    assert abs(T_h - (T - T2)) <= 1e3 * EPS * T


def test_strain_quadratic_part_is_K(seed):
    """At small amplitude the Green-Lagrange energy is 1/2 q^T K q (the linear model's K)."""
    case, model, _, _ = seed
    phi = model.reduced.phi
    rng = np.random.default_rng(2)
    q = rng.standard_normal(phi.shape[1]) * 1e-6
    qf = phi @ q
    U = ref.strain_energy(case, qf)
    U2 = 0.5 * qf @ (model.fe.K @ qf)
    assert abs(U - U2) <= 1e-5 * U2


# -- forces against finite differences of the NumPy energies -----------------------------------
def _best_fd_error(exact, fd_at_step, steps):
    errs = [abs(fd_at_step(h) - exact) for h in steps]
    return min(errs), errs


@pytest.mark.parametrize("kinematics", ["consistent", "seed"])
def test_strain_force_equals_fd_of_numpy_energy(seed, kinematics):
    case, model, _, funs = seed
    phi, K = model.reduced.phi, model.fe.K
    rng = np.random.default_rng(5)
    q, v, a = _physical_state(model, rng)
    f_se, _ = (np.array(x).ravel() for x in funs[kinematics].parts(q, v, a))

    def U_h(qr):
        qf = phi @ qr
        return ref.strain_energy(case, qf, kinematics=kinematics) - 0.5 * qf @ (K @ qf)

    # directions: every mode type, and one random direction
    lat = [i for i, t in enumerate(model.reduced.types) if t == "lateral"]
    dirs = [np.eye(q.size)[lat[0]], np.eye(q.size)[_mode_index(model, "torsional")]]
    dirs.append(rng.standard_normal(q.size))
    for d in dirs:
        d = d / np.linalg.norm(d) * np.linalg.norm(q)
        exact = -float(f_se @ d)
        # one step, h = 1e-4 (of |q|): the best of the study 1e-2, 1e-3, 1e-4 in every case
        # (the truncation error falls as h^2 to it: measured 2e-8 .. 6e-8 relative with the
        # consistent kinematics, 7e-13 .. 6e-9 with the seed's), each step costing two
        # evaluations of the NumPy energy (0.4-0.6 s)
        best, errs = _best_fd_error(
            exact, lambda h, d=d: (U_h(q + h * d) - U_h(q - h * d)) / (2 * h), [1e-4]
        )
        scale = max(abs(exact), 1e-12)
        assert best <= 1e-6 * scale, (exact, errs)


@pytest.mark.parametrize("kinematics", ["consistent", "seed"])
def test_kinetic_force_equals_lagrange_fd_of_numpy_energy(seed, kinematics):
    """f_ke = -(d/dt dT_h/dv - dT_h/dq), with T_h = T - 1/2 v^T M v, by nested differences of
    the NumPy T along q(t) = q + v t + a t^2 / 2."""
    case, model, _, funs = seed
    phi = model.reduced.phi
    Mr = phi.T @ (model.fe.M @ phi)
    rng = np.random.default_rng(8)
    q, v, a = _physical_state(model, rng)
    _, f_ke = (np.array(x).ravel() for x in funs[kinematics].parts(q, v, a))

    def T(qr, vr):
        return ref.kinetic_energy(case, phi @ qr, phi @ vr, kinematics=kinematics)

    d = rng.standard_normal(q.size)
    lat = [i for i, t in enumerate(model.reduced.types) if t == "lateral"]
    d[lat] *= 50.0  # weight the lateral modes, which carry the gyroscopic coupling
    # T is quadratic in v and in theta_y: central differences in them are exact at any step, so
    # a unit step keeps the round-off of T (its spin energy, ~1e4 J) small
    eps = 1.0

    def dTdv(t):
        qt, vt = q + v * t + 0.5 * a * t * t, v + a * t
        return (T(qt, vt + eps * d) - T(qt, vt - eps * d)) / (2 * eps)

    dTdq = (T(q + eps * d, v) - T(q - eps * d, v)) / (2 * eps)
    quad = float((Mr @ a) @ d)  # d/dt of the quadratic part's dT/dv . d

    def fd(tau):
        return -((dTdv(tau) - dTdv(-tau)) / (2 * tau) - quad - dTdq)

    exact = float(f_ke @ d)
    best, errs = _best_fd_error(exact, fd, [1e-1, 1e-2, 1e-3])
    assert abs(exact) > 0
    assert best <= 1e-5 * abs(exact), (exact, errs)


# -- linear parts --------------------------------------------------------------------------------
#: the Jacobian Functions built, by the forces Function (building one takes seconds)
_JACOBIANS: dict[int, tuple] = {}


def _jacobians(fun, q, v, a):
    n = q.size
    if id(fun) not in _JACOBIANS:
        qs, vs, as_ = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
        f = fun.forces(qs, vs, as_)
        J = ca.Function("J", [qs, vs, as_], [ca.jacobian(f, x) for x in (qs, vs, as_)])
        _JACOBIANS[id(fun)] = (fun, J)  # the Function kept: its id is not reused
    J = _JACOBIANS[id(fun)][1]
    return [np.array(x) for x in J(q, v, a)]


@pytest.mark.parametrize("kinematics", ["consistent", "seed"])
def test_linear_parts_vanish_at_rest(seed, kinematics):
    _, model, _, funs = seed
    n = model.reduced.n_modes
    z = np.zeros(n)
    k_scale = np.abs(model.reduced.stiffness_0).max()
    f = np.array(funs[kinematics].forces(z, z, z)).ravel()
    assert np.all(f == 0.0)
    for J in _jacobians(funs[kinematics], z, z, z):
        assert np.abs(J).max() <= 1e-14 * k_scale


def test_linear_parts_about_a_rigid_spin(seed):
    """At theta_x = alpha, theta_x' = Omega (any alpha): no force, no stiffness, no mass with the
    consistent kinematics; d f / d v is the skew gyroscopic matrix. The seed's literal field
    leaves a stiffness there (measured: 0.55 of the largest modal stiffness at alpha = 1 rad,
    0.094 at 37.3 rad; asserted above 1e-2)."""
    _, model, _, funs = seed
    red = model.reduced
    n = red.n_modes
    rt = _mode_index(model, "rigid", "torsional")
    k_scale = np.abs(red.stiffness_0).max()
    for alpha in (0.0, 1.0, 37.3):
        q = np.zeros(n)
        v = np.zeros(n)
        q[rt] = alpha / red.phi[DOF.TX, rt]
        v[rt] = 10.5 / red.phi[DOF.TX, rt]
        Jq, Jv, Ja = _jacobians(funs["consistent"], q, v, np.zeros(n))
        f = np.array(funs["consistent"].forces(q, v, np.zeros(n))).ravel()
        assert np.abs(f).max() <= 1e-12
        assert np.abs(Jq).max() <= 1e-12 * k_scale
        assert np.abs(Ja).max() <= 1e-14
        G = -Jv
        assert np.abs(G).max() > 1e-6  # the gyroscopic coupling exists
        assert np.abs(G + G.T).max() <= 1e-12 * np.abs(G).max()
        Jq_seed = _jacobians(funs["seed"], q, v, np.zeros(n))[0]
        if alpha == 0.0:
            assert np.abs(Jq_seed).max() <= 1e-12 * k_scale
        else:
            assert np.abs(Jq_seed).max() >= 1e-2 * k_scale


def _rotate_about_axis(qf: np.ndarray, alpha: float) -> np.ndarray:
    """Rigid rotation by alpha about x of a deformed configuration: (v, w) and the fixed-axis
    tilts rotate, theta_x -> theta_x + alpha (theta_z, -theta_y rotate like v', w')."""
    out = qf.copy().reshape(-1, NDOF_NODE)
    c, s = math.cos(alpha), math.sin(alpha)
    v, w = out[:, DOF.V].copy(), out[:, DOF.W].copy()
    out[:, DOF.V], out[:, DOF.W] = c * v - s * w, s * v + c * w
    tz, my = out[:, DOF.TZ].copy(), -out[:, DOF.TY].copy()
    out[:, DOF.TZ], out[:, DOF.TY] = c * tz - s * my, -(s * tz + c * my)
    out[:, DOF.TX] += alpha
    return out.ravel()


def test_strain_energy_invariant_under_rigid_rotation_consistent_only():
    """Objectivity: a rigid rotation of a deformed string about its axis does not change its
    strain energy (the consistent field; the seed's eq. 6 changes it by k_s G A-sized terms)."""
    case = tube_case(10.0, elements=4)
    rng = np.random.default_rng(3)
    qf = rng.standard_normal(case.n_elements * NDOF_NODE + NDOF_NODE) * 1e-3
    base = ref.strain_energy(case, qf)
    base_seed = ref.strain_energy(case, qf, kinematics="seed")
    for alpha in (0.7, 2.0):
        rot = _rotate_about_axis(qf, alpha)
        assert abs(ref.strain_energy(case, rot) - base) <= 1e-10 * base
        assert abs(ref.strain_energy(case, rot, kinematics="seed") - base_seed) > 1e-3 * base_seed


# -- spinning shaft: forward / backward whirl -------------------------------------------------
def _whirl_frequencies(case, omega, kinematics, n_modes=3):
    """Lateral eigenfrequencies (rad/s) of the spinning string, linearised about the spin, with
    their whirl sense (+1 forward: (v, w) orbit in the sense of the spin)."""
    fe = assemble(case, shear=False)
    free = fe.free
    phi = np.eye(fe.n_dofs)[:, free]
    data = nonlinear_data(case, phi, shear=False, kinematics=kinematics)
    fun = nonlinear_functions(data)
    n = free.size
    v = np.zeros(n)
    tx = [k for k, dof in enumerate(free) if dof % NDOF_NODE == DOF.TX]
    v[tx] = omega
    _, Jv, _ = _jacobians(fun, np.zeros(n), v, np.zeros(n))
    M = fe.M.toarray()[np.ix_(free, free)]
    K = fe.K.toarray()[np.ix_(free, free)]
    lat = [k for k, dof in enumerate(free) if dof % NDOF_NODE in (DOF.V, DOF.W, DOF.TY, DOF.TZ)]
    M, K, G = M[np.ix_(lat, lat)], K[np.ix_(lat, lat)], -Jv[np.ix_(lat, lat)]
    m = len(lat)
    A = np.block([[np.zeros((m, m)), np.eye(m)], [-np.linalg.solve(M, K), -np.linalg.solve(M, G)]])
    lam, vec = np.linalg.eig(A)
    comps = [free[k] % NDOF_NODE for k in lat]
    iv = [i for i, c in enumerate(comps) if c == DOF.V]
    iw = [i for i, c in enumerate(comps) if c == DOF.W]
    out = []
    for k in np.argsort(np.abs(lam.imag)):
        if lam[k].imag <= 0:
            continue
        x = vec[:m, k]
        # x(t) = Re(x e^{i w t}): the time mean of v w' - w v' is -w Im(conj(V) W)
        # (v = cos wt, w = sin wt: V = 1, W = -i, forward, mean +w)
        sense = np.sign(-np.sum(np.imag(np.conj(x[iv]) * x[iw])) * lam[k].imag)
        out.append((lam[k].imag, sense))
        if len(out) == 2 * n_modes:
            break
    return out


@pytest.mark.parametrize("kinematics", ["consistent", "seed"])
def test_spinning_shaft_whirl_split_against_closed_form(kinematics):
    """Uniform simply supported Rayleigh shaft (Euler-Bernoulli shape functions, rotary inertia),
    spinning at Omega: (rho A + rho I k^2) w^2 -+ rho I_p Omega k^2 w - E I k^4 = 0, k = n pi / L,
    forward whirl (-) above backward (+). The seed's omega_x = theta_x' + theta_y theta_z' puts
    the forward whirl below the backward one."""
    L, D_o, D_i = 2.0, 0.2, 0.1
    case = tube_case(L, outer_diameter=D_o, inner_diameter=D_i, elements=24)
    sec, mat = case.sections[0], case.sections[0].material
    rho, E = mat.density, mat.youngs_modulus
    A, I, Ip = sec.area, sec.inertia, sec.polar_inertia
    w1 = (math.pi / L) ** 2 * math.sqrt(E * I / (rho * A))
    omega = 6.0 * w1  # split ratio 1 + 2 Omega r_g / c_0 ~ 1.09
    got = _whirl_frequencies(case, omega, kinematics)
    for n_mode in (1, 2):
        k = n_mode * math.pi / L
        a, b, c = rho * A + rho * I * k * k, rho * Ip * omega * k * k, E * I * k**4
        fwd = (b + math.sqrt(b * b + 4 * a * c)) / (2 * a)
        bwd = (-b + math.sqrt(b * b + 4 * a * c)) / (2 * a)
        assert fwd / bwd > 1.05  # a visible split
        pair = got[2 * (n_mode - 1) : 2 * n_mode]
        freqs = sorted(p[0] for p in pair)
        assert abs(freqs[0] - bwd) <= 1e-4 * bwd
        assert abs(freqs[1] - fwd) <= 1e-4 * fwd
        sense_of_higher = max(pair)[1]
        assert sense_of_higher == (1.0 if kinematics == "consistent" else -1.0)


def test_nonlinear_data_errors(seed):
    case, model, _, _ = seed
    with pytest.raises(ValueError, match="kinematics: got 'exact'"):
        nonlinear_data(case, model.reduced.phi, kinematics="exact")
    with pytest.raises(ValueError, match=r"phi: got shape \(3, 2\)"):
        nonlinear_data(case, np.zeros((3, 2)))
    with pytest.raises(ValueError, match="gauss: got 0"):
        nonlinear_data(case, model.reduced.phi, gauss=0)
    # the data hold no CasADi object: they pickle
    import pickle

    d = pickle.loads(pickle.dumps(nonlinear_data(case, model.reduced.phi)))
    assert dataclasses.is_dataclass(d) and d.n == model.reduced.n_modes


def test_mapped_forces_and_mass_jacobian_equal_whole_string_energies(seed):
    """``forces`` (mapped over the Gauss points, MX) = ``parts`` (gradient and Lagrange's
    equations of the whole string's SX energies), and ``mass_jacobian`` = d f_ke / d a."""
    _, model, _, funs = seed
    rng = np.random.default_rng(21)
    q, v, a = _physical_state(model, rng)
    for fun in funs.values():
        f = np.array(fun.forces(q, v, a)).ravel()
        f_se, f_ke = (np.array(x).ravel() for x in fun.parts(q, v, a))
        assert np.abs(f - f_se - f_ke).max() <= 1e-11 * np.abs(f).max()
        _, _, Ja = _jacobians_of_parts(fun, q, v, a)
        J = np.array(fun.mass_jacobian(q))
        assert np.abs(Ja).max() > 0
        assert np.abs(J - Ja).max() <= 1e-12 * np.abs(Ja).max()


def _jacobians_of_parts(fun, q, v, a):
    n = q.size
    qs, vs, as_ = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
    f_ke = fun.parts(qs, vs, as_)[1]
    J = ca.Function("J", [qs, vs, as_], [ca.jacobian(f_ke, x) for x in (qs, vs, as_)])
    return [np.array(x) for x in J(q, v, a)]
