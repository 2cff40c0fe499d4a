"""Finite-element model against closed-form references (docs/model.md sections 2-5 and 7).

Every test builds its case from the dataclasses of :mod:`drillopt.io.case`, imposes the boundary
conditions of its reference by selecting DOF subsets of the assembled matrices, and solves the
dense eigenproblem with ``scipy.linalg.eigh``. Mesh-convergence tests refine the mesh by 2 three
times and check (a) that the observed order log2(e_h / e_{h/2}) is the order the element should
have, and (b) that the finest mesh is within a stated tolerance of the reference.

Orders used below (h = element length):

- linear axial / torsional elements with consistent mass: frequency error ~ (k h)^2 / 24, order 2;
- Euler-Bernoulli Hermite cubics: frequencies and buckling loads, order 4;
- Timoshenko interdependent interpolation (Friedman and Kosmatka 1993): the shear strain
  v' - theta_z is constant on each element by construction, so a mode whose shear varies along
  the element is captured to O(h) in strain, O(h^2) in eigenvalue. For a stocky beam the shear
  term dominates and the observed order is 2 (for a slender one the h^4 bending error dominates
  on coarse meshes).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq
from scipy.special import jv

from drillopt.fe import DOF, assemble
from drillopt.io.case import (
    BitRock,
    Borehole,
    Case,
    Contact,
    Damping,
    Fluid,
    HookLoadSupport,
    Material,
    OperatingPoint,
    Section,
    Stabilizer,
)
from drillopt.reduced.modes import compute_modes, reduce, system_matrices
from drillopt.reduced.prestress import (
    critical_bit_force,
    effective_axial_force,
    hook_load,
    static_solution,
    steel_weight,
    true_axial_force,
    weight,
)

STEEL = Material(youngs_modulus=210e9, density=7850.0, poisson_ratio=0.29, shear_factor=6.0 / 7.0)
#: stocky and slender tube cross-section (m): r^2 = I / A = (D_o^2 + D_i^2) / 16 = 3.125e-3 m2
D_O, D_I = 0.2, 0.1


# -- case builders ----------------------------------------------------------------------------
def build_case(
    sections: tuple[Section, ...],
    *,
    fluid_density: float = 0.0,
    inlet_velocity: float = 0.0,
    borehole_diameter: float | None = None,
    stabilizers: tuple[Stabilizer, ...] = (),
    bit_force: float = 0.0,
) -> Case:
    """A Case from sections; the non-FE data (bit-rock, contact, damping) are the seed's."""
    d_ch = 1.5 * max(s.outer_diameter for s in sections)
    return Case(
        name="analytic",
        sections=sections,
        borehole=Borehole(d_ch if borehole_diameter is None else borehole_diameter),
        fluid=Fluid(
            density=fluid_density,
            inlet_velocity=inlet_velocity,
            drag_coefficient=0.0125,
            viscous_damping=0.0,
        ),
        bit_rock=BitRock(3.429e-3, 5.672e-8, 1.374e-4, 9.537e6, 1.475e3, 2.0),
        contact=Contact(stiffness=1e8, friction=5e-4),
        damping=Damping(
            rayleigh_mass=0.01, rayleigh_stiffness=3e-4, rigid_axial=0.05, rigid_torsional=0.05
        ),
        operating_point=OperatingPoint(rotary_speed=100 * 2 * math.pi / 60, bit_force=bit_force),
        hook_load=HookLoadSupport(minimum=408e3, maximum=1078e3),
        stabilizers=stabilizers,
    )


def tube_case(
    length: float,
    outer_diameter: float = D_O,
    inner_diameter: float = D_I,
    elements: int = 10,
    fluid_density: float = 0.0,
) -> Case:
    """One uniform steel tube, no stabilizer, no flow (fluid density 0: no added mass)."""
    sec = Section("tube", length, outer_diameter, inner_diameter, elements, STEEL)
    return build_case((sec,), fluid_density=fluid_density)


@pytest.fixture
def make_case():
    """Factory of one-section uniform steel tube cases (see :func:`tube_case`)."""
    return tube_case


def seed_like_case(
    pipe_elements: int = 12,
    collar_elements: int = 6,
    pipe_length: float = 140.0,
    collar_length: float = 20.0,
    bit_force: float = 20e3,
    inlet_velocity: float = 1.5,
) -> Case:
    """The seed's pipe + collar string (docs/model.md section 1), stabilizer at the joint."""
    pipe = Section("drill pipe", pipe_length, 0.127, 0.095, pipe_elements, STEEL)
    collar = Section("drill collar", collar_length, 0.2286, 0.0762, collar_elements, STEEL)
    return build_case(
        (pipe, collar),
        fluid_density=1200.0,
        inlet_velocity=inlet_velocity,
        borehole_diameter=0.3,
        stabilizers=(Stabilizer(position=pipe_length, stiffness=17.5e6),),
        bit_force=bit_force,
    )


# -- helpers ---------------------------------------------------------------------------------
def dofs(fe, components, drop_nodes=()) -> np.ndarray:
    """Sorted global DOFs of ``components`` at every node except ``drop_nodes`` (per component).

    ``drop_nodes`` is a sequence of (node, component) pairs to hold at zero.
    """
    idx = set()
    for c in components:
        idx.update(fe.mesh.dofs(c).tolist())
    for node, c in drop_nodes:
        idx.discard(fe.mesh.dof(node, c))
    return np.array(sorted(idx))


def sub(matrix, idx: np.ndarray) -> np.ndarray:
    """Dense submatrix on the DOF subset ``idx``."""
    return matrix.toarray()[np.ix_(idx, idx)]


def frequencies_hz(K, M, idx: np.ndarray) -> np.ndarray:
    lam = sla.eigh(sub(K, idx), sub(M, idx), eigvals_only=True)
    return np.sqrt(np.maximum(lam, 0.0)) / (2 * np.pi)


def assert_converges(errors, order: float, tol: float, slack: float = 0.35) -> np.ndarray:
    """Errors of meshes refined by 2 (rows), one column per quantity.

    The observed order log2(e_i / e_{i+1}) must be within ``slack`` of ``order`` and the finest
    mesh within ``tol``. Returns the observed orders.
    """
    err = np.abs(np.asarray(errors, float))
    err = err[:, None] if err.ndim == 1 else err
    rates = np.log2(err[:-1] / err[1:])
    assert np.all(np.abs(rates - order) < slack), f"observed orders {rates}, expected {order}"
    assert np.all(err[-1] < tol), f"finest-mesh errors {err[-1]}, tolerance {tol}"
    return rates


def linear_element_frequency(c: float, k: float, h: float) -> float:
    """Discrete dispersion of linear elements with consistent mass on a uniform mesh (Hz).

    omega_h^2 = (6 c^2 / h^2) (1 - cos k h) / (2 + cos k h) (e.g. Hughes, The Finite Element
    Method, 1987, section 9.2; Cook et al., Concepts and Applications of FEA, section 11.4). For
    free-free and fixed-free rods the discrete modes sample the exact ones, so this is exact.
    """
    return math.sqrt(6 * c**2 / h**2 * (1 - math.cos(k * h)) / (2 + math.cos(k * h))) / (
        2 * math.pi
    )


# -- 1-2. axial rod and torsional shaft -------------------------------------------------------
ROD_MESHES = (50, 100, 200)
ROD_LENGTH = 10.0


def rod_errors(component: DOF, bc: str) -> tuple[np.ndarray, np.ndarray, list[int]]:
    """Relative frequency errors of modes 1-3 (rows: meshes), the dispersion-relation errors and
    the rigid-mode counts, for the axial (u) or torsional (theta_x) field.

    References (Rao, Vibration of Continuous Systems, 2007, sections 9.3 and 5.4 / Meirovitch):
    free-free f_n = n c / (2 L); fixed-free f_n = (2 n - 1) c / (4 L); c = sqrt(E / rho) axially
    (stiffness E A, inertia rho A) and c = sqrt(G / rho) in torsion (G I_p, rho I_p).
    """
    mat = STEEL
    modulus = mat.youngs_modulus if component == DOF.U else mat.shear_modulus
    c = math.sqrt(modulus / mat.density)
    n = np.arange(1, 4)
    if bc == "free-free":
        k = n * np.pi / ROD_LENGTH
    else:
        k = (2 * n - 1) * np.pi / (2 * ROD_LENGTH)
    exact = c * k / (2 * np.pi)
    errors, disp_errors, rigid = [], [], []
    for ne in ROD_MESHES:
        fe = assemble(tube_case(ROD_LENGTH, elements=ne))
        drop = [] if bc == "free-free" else [(0, component)]
        idx = dofs(fe, [component], drop)
        f = frequencies_hz(fe.K, fe.M, idx)
        if bc == "free-free":
            # rigid-body modes: frequency below 1e-6 of the first elastic frequency
            rigid.append(int(np.sum(f < 1e-6 * exact[0])))
            f = f[1:]
        h = ROD_LENGTH / ne
        disc = np.array([linear_element_frequency(c, kk, h) for kk in k])
        errors.append(f[:3] / exact - 1)
        disp_errors.append(f[:3] / disc - 1)
    return np.array(errors), np.array(disp_errors), rigid


@pytest.mark.parametrize("component", [DOF.U, DOF.TX], ids=["axial", "torsion"])
@pytest.mark.parametrize("bc", ["free-free", "fixed-free"])
def test_rod_and_shaft_frequencies(component, bc):
    """Axial rod and torsional shaft, modes 1-3 (formulas in :func:`rod_errors`).

    Tolerance 1.5e-4 on the finest mesh (200 elements): linear elements with consistent mass
    overestimate by (k h)^2 / 24 to leading order, 9.3e-5 for k = 3 pi / L; the error is known in
    closed form, so the FE frequencies must also equal the discrete dispersion relation to 1e-9
    (dense eigh round-off), which checks the assembled consistent mass and stiffness exactly.
    """
    errors, disp_errors, rigid = rod_errors(component, bc)
    assert np.all(errors > 0), "consistent mass must overestimate the frequencies"
    assert_converges(errors, order=2.0, tol=1.5e-4, slack=0.05)
    assert np.abs(disp_errors).max() < 1e-9
    if bc == "free-free":
        assert rigid == [1] * len(ROD_MESHES), "exactly one rigid-body mode per field"


# -- 3. simply supported Timoshenko beam -----------------------------------------------------
BEAM_LENGTH = 1.5  # L / D = 7.5: stocky, shear and rotary inertia matter
BEAM_MESHES = (16, 32, 64)


def timoshenko_ss_omega(k, E, ksG, rho, A, I, rotary):
    """Lower root w (rad/s) of the Timoshenko frequency equation of a simply supported beam.

    With v = a sin(k x), theta_z = b cos(k x), k = n pi / L in
    rho A v_tt = k_s G A (v'' - theta_z'), J theta_tt = E I theta_z'' + k_s G A (v' - theta_z)
    (J = rho I the rotary inertia per metre) the determinant gives (Timoshenko 1921; Han,
    Benaroya and Wei 1999, hinged-hinged case)

        (rho J / (k_s G)) w^4 - (J k^2 + rho E I k^2 / (k_s G) + rho A) w^2 + E I k^4 = 0,

    i.e. with J = rho I: (rho^2 I / (k_s G)) w^4 - (rho I k^2 (1 + E / (k_s G)) + rho A) w^2
    + E I k^4 = 0. For k_s G -> inf and J -> 0 the lower root is w^2 = E I k^4 / (rho A)
    (Euler-Bernoulli); :func:`test_timoshenko_formula_limits` checks that.
    """
    a = rho * rotary / ksG
    b = rotary * k**2 + rho * E * I * k**2 / ksG + rho * A
    c = E * I * k**4
    return math.sqrt(2 * c / (b + math.sqrt(b * b - 4 * a * c)))  # cancellation-free lower root


def timoshenko_ss_frequency(n: int, length: float, section: Section) -> float:
    """Mode ``n`` of the SS Timoshenko beam (Hz), see :func:`timoshenko_ss_omega`."""
    m = section.material
    k = n * math.pi / length
    w = timoshenko_ss_omega(
        k,
        m.youngs_modulus,
        m.shear_factor * m.shear_modulus,
        m.density,
        section.area,
        section.inertia,
        m.density * section.inertia,
    )
    return w / (2 * math.pi)


def test_timoshenko_formula_limits():
    """The reference reduces to Euler-Bernoulli sqrt(E I / (rho A)) k^2 for k_s G -> inf and
    rho I -> 0 (1e-9), to the Rayleigh beam E I k^4 / (rho A + rho I k^2) for k_s G -> inf, and
    shear plus rotary inertia lower the stocky beam's frequencies."""
    sec = Section("t", BEAM_LENGTH, D_O, D_I, 1, STEEL)
    E, rho, A, I = STEEL.youngs_modulus, STEEL.density, sec.area, sec.inertia
    ksG = STEEL.shear_factor * STEEL.shear_modulus
    for n in (1, 2, 3):
        k = n * math.pi / BEAM_LENGTH
        eb = math.sqrt(E * I / (rho * A)) * k**2
        assert timoshenko_ss_omega(k, E, 1e30, rho, A, I, 0.0) == pytest.approx(eb, rel=1e-9)
        rayleigh = math.sqrt(E * I * k**4 / (rho * A + rho * I * k**2))
        assert timoshenko_ss_omega(k, E, 1e30, rho, A, I, rho * I) == pytest.approx(
            rayleigh, rel=1e-9
        )
        assert timoshenko_ss_omega(k, E, ksG, rho, A, I, rho * I) < rayleigh < eb


def beam_errors(shear: bool, plane: str) -> np.ndarray:
    """Relative error of modes 1-3 of the SS beam against the Timoshenko root (rows: meshes)."""
    sec = Section("t", BEAM_LENGTH, D_O, D_I, 1, STEEL)
    exact = np.array([timoshenko_ss_frequency(n, BEAM_LENGTH, sec) for n in (1, 2, 3)])
    disp, rot = (DOF.V, DOF.TZ) if plane == "v" else (DOF.W, DOF.TY)
    out = []
    for ne in BEAM_MESHES:
        fe = assemble(tube_case(BEAM_LENGTH, elements=ne), shear=shear)
        idx = dofs(fe, [disp, rot], [(0, disp), (-1, disp)])  # v = 0 at both ends, moment free
        out.append(frequencies_hz(fe.K, fe.M, idx)[:3] / exact - 1)
    return np.array(out)


@pytest.mark.parametrize("plane", ["v", "w"])
def test_simply_supported_timoshenko_beam(plane):
    """SS stocky beam (L / D = 7.5), modes 1-3, in both bending planes.

    Tolerance 1e-3 on the finest mesh (64 elements; the brief's 0.1 %); order 2 (see the module
    docstring). Euler-Bernoulli elements (with rotary inertia: a Rayleigh beam) miss the shear
    flexibility: they must be off by more than 1 % (measured 2 %, 7 %, 14 %), ten times the
    tolerance, on every mesh.
    """
    timo = beam_errors(True, plane)
    assert_converges(timo, order=2.0, tol=1e-3)
    eb = beam_errors(False, plane)
    assert np.all(eb > 1e-2)


def test_bending_planes_agree():
    """The v and w planes are the same beam: equal frequencies to 1e-10 (round-off)."""
    for shear in (True, False):
        fe = assemble(tube_case(BEAM_LENGTH, elements=16), shear=shear)
        fv = frequencies_hz(fe.K, fe.M, dofs(fe, [DOF.V, DOF.TZ], [(0, DOF.V), (-1, DOF.V)]))
        fw = frequencies_hz(fe.K, fe.M, dofs(fe, [DOF.W, DOF.TY], [(0, DOF.W), (-1, DOF.W)]))
        np.testing.assert_allclose(fv, fw, rtol=1e-10)


# -- 4. pinned-pinned column ------------------------------------------------------------------
COLUMN_MESHES = (4, 8, 16)


def column_errors(length: float, shear: bool) -> dict[str, np.ndarray]:
    """Lowest P of K phi = P K_g(1) phi (N_eff = -P uniform), pinned-pinned, against
    Euler P_e = pi^2 E I / L^2, Engesser P_e / (1 + P_e / (k_s G A)) and Haringx
    (sqrt(1 + 4 P_e / (k_s G A)) - 1) k_s G A / 2 (Timoshenko and Gere, Theory of Elastic
    Stability, 1961, section 2.17; Ziegler 1982 for the two shear corrections)."""
    sec = Section("t", length, D_O, D_I, 1, STEEL)
    m = STEEL
    p_e = math.pi**2 * m.youngs_modulus * sec.inertia / length**2
    s = m.shear_factor * m.shear_modulus * sec.area
    refs = {
        "euler": p_e,
        "engesser": p_e / (1 + p_e / s),
        "haringx": (math.sqrt(1 + 4 * p_e / s) - 1) * s / 2,
    }
    out = {k: [] for k in refs}
    for ne in COLUMN_MESHES:
        fe = assemble(tube_case(length, elements=ne), shear=shear)
        idx = dofs(fe, [DOF.V, DOF.TZ], [(0, DOF.V), (-1, DOF.V)])
        # K phi = P Kg phi with Kg >= 0 and K > 0 here: the largest mu = 1 / P of Kg = mu K
        mu = sla.eigh(sub(fe.unit_geometric_stiffness(), idx), sub(fe.K, idx), eigvals_only=True)
        for k, ref in refs.items():
            out[k].append(1 / mu[-1] / ref - 1)
    return {k: np.array(v) for k, v in out.items()}


def test_pinned_column_euler_and_engesser():
    """Slender column (L / D = 30): Euler-Bernoulli elements converge to Euler's load (order 4,
    tolerance 1e-5 at 16 elements) and Timoshenko elements to the Engesser shear-corrected load
    (order between 2 and 4, tolerance 2e-5: below 1 % of the shear correction, so the correction
    is resolved). The Engesser correction here is -0.26 %, so Timoshenko elements
    must be more than 2e-3 from Euler's load: the test tells the two apart.

    Engesser, not Haringx, because K_g uses the total slope v' (docs/model.md section 3,
    int N_eff v'^2): the Ritz equations with v = a sin(k x), theta = b cos(k x) give exactly
    P = P_e / (1 + P_e / (k_s G A)).
    """
    eb = column_errors(6.0, shear=False)
    assert_converges(eb["euler"], order=4.0, tol=1e-5, slack=0.3)
    timo = column_errors(6.0, shear=True)
    # mixed convergence: h^4 of the bending interpolation, h^2 of the constant shear strain;
    # so the observed order must lie between 2 and 4 (measured 3.3, 2.7)
    assert_converges(timo["engesser"], order=3.0, tol=2e-5, slack=1.0)
    assert abs(timo["euler"][-1]) > 2e-3


def test_stocky_column_is_engesser_not_haringx():
    """Stocky column (L / D = 5): Engesser and Haringx differ by 0.67 %; the Timoshenko elements
    converge (order 2) to Engesser within 5e-4 at 16 elements and stay > 5e-3 from Haringx."""
    timo = column_errors(1.0, shear=True)
    assert_converges(timo["engesser"], order=2.0, tol=5e-4)
    assert abs(timo["haringx"][-1]) > 5e-3


# -- 5. Greenhill: heavy column clamped at the bottom -----------------------------------------
GREENHILL_MESHES = (8, 16, 32)


def greenhill_constant() -> float:
    """(q L^3 / E I)_cr = (9 / 4) j^2, j the first zero of J_{-1/3} (Greenhill 1881; Timoshenko
    and Gere 1961, section 2.10): 7.8373."""
    j = brentq(lambda z: jv(-1.0 / 3.0, z), 1.5, 2.2, xtol=1e-14)
    return 9.0 / 4.0 * j * j


def greenhill_errors(shear: bool, length: float = 20.0) -> np.ndarray:
    """q_cr from K phi = q K_g(x) phi (N_eff = -q x, x from the free top), clamped last node."""
    out = []
    for ne in GREENHILL_MESHES:
        fe = assemble(tube_case(length, elements=ne), shear=shear)
        sec = fe.case.sections[0]
        idx = dofs(fe, [DOF.V, DOF.TZ], [(-1, DOF.V), (-1, DOF.TZ)])
        kg = fe.geometric_stiffness(fe.mesh.x)  # N_eff = +x; K + q K_g(-x) singular
        mu = sla.eigh(sub(kg, idx), sub(fe.K, idx), eigvals_only=True)
        ei = sec.material.youngs_modulus * sec.inertia
        out.append((1 / mu[-1]) * length**3 / ei / greenhill_constant() - 1)
    return np.array(out)


def test_greenhill_constant():
    assert greenhill_constant() == pytest.approx(7.837, abs=5e-4)


def test_greenhill_heavy_column():
    """Euler-Bernoulli elements: q_cr L^3 / (E I) = 7.8373 to 1e-6 at 32 elements, order 4.

    Timoshenko elements (L / D = 100): shear lowers q_cr, by less than the Engesser factor
    q L / (k_s G A) of the largest compression (1.8e-4); measured -8.7e-5.
    """
    assert_converges(greenhill_errors(False), order=4.0, tol=1e-6, slack=0.3)
    timo = greenhill_errors(True)[-1]
    sec = Section("t", 20.0, D_O, D_I, 1, STEEL)
    bound = (
        greenhill_constant()
        * STEEL.youngs_modulus
        * sec.inertia
        / 20.0**2
        / (STEEL.shear_factor * STEEL.shear_modulus * sec.area)
    )
    assert -bound < timo < 0


# -- 6. structural properties -----------------------------------------------------------------
def rigid_body_vectors(fe) -> np.ndarray:
    """The six rigid motions of a free 3D beam: translations u, v, w, twist theta_x, rotation
    about z (v = x a, theta_z = a) and about y (w = -x a, theta_y = a; theta_y = -w')."""
    x, n = fe.mesh.x, fe.n_dofs
    R = np.zeros((n, 6))
    for j, c in enumerate((DOF.U, DOF.V, DOF.W, DOF.TX)):
        R[fe.mesh.dofs(c), j] = 1.0
    R[fe.mesh.dofs(DOF.V), 4], R[fe.mesh.dofs(DOF.TZ), 4] = x, 1.0
    R[fe.mesh.dofs(DOF.W), 5], R[fe.mesh.dofs(DOF.TY), 5] = -x, 1.0
    return R


def test_structural_matrix_properties(make_case):
    """M, K, M_f and K_g symmetric (1e-13); M positive definite; K positive semidefinite with
    exactly the six rigid motions as null space (|K r| / (|K| |r|) < 1e-12 and a gap of more than
    1e6 between the sixth and seventh eigenvalue of (K, M)); C_f not symmetric with flow."""
    case = make_case(10.0, elements=10, fluid_density=1200.0)
    fe = assemble(case)
    M, K, Mf = fe.M.toarray(), fe.K.toarray(), fe.M_f.toarray()
    rng = np.random.default_rng(1)
    Kg = fe.geometric_stiffness(rng.normal(size=fe.mesh.n_nodes) * 1e5).toarray()
    for name, A in (("M", M), ("K", K), ("M_f", Mf), ("K_g", Kg)):
        assert np.abs(A - A.T).max() <= 1e-13 * np.abs(A).max(), name
    assert np.linalg.eigvalsh(M).min() > 0
    sla.cholesky(M)  # raises if M is not positive definite
    R = rigid_body_vectors(fe)
    assert np.linalg.norm(K @ R, axis=0).max() < 1e-12 * np.abs(K).max() * np.sqrt(fe.n_dofs)
    lam = sla.eigh(K, M, eigvals_only=True)
    assert lam[5] >= -1e-8 * lam[-1] and np.all(lam[6:] > 0)
    assert lam[6] > 1e6 * max(abs(lam[:6]).max(), 1e-300)
    Cf = fe.fluid_damping(fe.fluid(1.5)).toarray()
    assert np.abs(Cf - Cf.T).max() > 1e-3 * np.abs(Cf).max()


def test_fluid_at_rest_is_added_mass_only(make_case):
    """rho_f > 0, U_i = 0, k = 0: K_f = C_f = 0 exactly, f_f = 0 and p_cte = 0 to round-off
    (1e-12 of M_f g and of rho_f g L, the terms that cancel), while M_f carries the lateral added
    mass (rho_f A_i + chi rho_f A_o) per metre (docs/model.md section 4), chi =
    ((D_ch/D_o)^2 + 1) / ((D_ch/D_o)^2 - 1), and nothing on the axial and torsional DOFs."""
    rho_f, length = 1200.0, 10.0
    case = make_case(length, elements=10, fluid_density=rho_f)
    fe = assemble(case)
    fl = fe.fluid(0.0)
    assert fe.fluid_stiffness(fl).count_nonzero() == 0
    assert fe.fluid_damping(fl).count_nonzero() == 0
    sec = case.sections[0]
    g = case.gravity
    assert np.abs(fe.fluid_load(fl)).max() < 1e-12 * rho_f * sec.inner_area * g * length
    assert abs(fl.pump_pressure) < 1e-12 * rho_f * g * length
    Mf = fe.M_f
    r2 = (case.borehole.diameter / sec.outer_diameter) ** 2
    chi = (r2 + 1) / (r2 - 1)
    per_metre = rho_f * sec.inner_area + chi * rho_f * sec.outer_area
    R = rigid_body_vectors(fe)
    for j in (1, 2):  # v and w translations
        assert R[:, j] @ (Mf @ R[:, j]) == pytest.approx(per_metre * length, rel=1e-12)
    for c in (DOF.U, DOF.TX):
        assert abs(Mf[fe.mesh.dofs(c)]).sum() == 0
    # steel mass sanity: rho A L in each translation
    assert R[:, 0] @ (fe.M @ R[:, 0]) == pytest.approx(STEEL.density * sec.area * length, rel=1e-12)


# -- 7. rigid-body modes of the seed boundary conditions --------------------------------------
@pytest.fixture(scope="module")
def seed_like():
    case = seed_like_case()
    fe = assemble(case)
    return case, fe


def test_seed_boundary_conditions_rigid_modes(seed_like):
    """docs/model.md sections 6-7: v = w = 0 at top and bit, axial and torsion free: exactly two
    rigid-body modes, one axial (u uniform) and one torsional (theta_x uniform); every mode is
    pure (energy share > 0.999) because the linear blocks decouple."""
    case, fe = seed_like
    fluid = fe.fluid()
    assert critical_bit_force(fe, fluid) > case.operating_point.bit_force  # stable setpoint
    modes = compute_modes(fe)
    rigid = [i for i, t in enumerate(modes.types) if t == "rigid"]
    assert len(rigid) == 2
    assert sorted(modes.directions[i] for i in rigid) == ["axial", "torsional"]
    for i in rigid:
        comp = DOF.U if modes.directions[i] == "axial" else DOF.TX
        shape = modes.shapes[fe.mesh.dofs(comp), i]
        np.testing.assert_allclose(shape, shape[0], rtol=1e-6)
    # compute_modes clips omega^2 < 0 to 0 Hz, so check the raw eigenvalues: the rigid ones
    # (Rayleigh quotients of the mass-normalised shapes) are round-off next to the first elastic
    K_sys, _ = system_matrices(fe, case.operating_point.bit_force)
    lam = np.einsum("ij,ij->j", modes.shapes, K_sys @ modes.shapes)
    elastic = [i for i in range(len(modes.types)) if i not in rigid]
    assert np.all(lam[elastic] > 0)
    assert np.abs(lam[rigid]).max() < 1e-6 * lam[elastic].min()
    assert np.all(modes.shares.max(axis=1) > 0.999)


def test_buckled_setpoint_does_not_replace_rigid_modes():
    """Above f_c,cr (69 kN for this string) K_sys is indefinite: the buckled modes are typed
    "unstable" (not "rigid", which stays with the axial and torsional rigid-body modes), and
    reduce() refuses the setpoint with an error naming the bit force and the limit."""
    case = seed_like_case(bit_force=80e3)
    fe = assemble(case)
    assert critical_bit_force(fe, fe.fluid()) < case.operating_point.bit_force
    modes = compute_modes(fe)
    assert modes.types.count("unstable") >= 2  # the buckled x-y and x-z lateral modes
    rigid = sorted(d for t, d in zip(modes.types, modes.directions, strict=True) if t == "rigid")
    assert rigid == ["axial", "torsional"]
    with pytest.raises(ValueError, match="bit_force: got 80000 N, expected less than the crit"):
        reduce(fe)


# -- 8. reduced model pieces ------------------------------------------------------------------
SETPOINTS = [(50e3, 0.5), (5e3, 3.0)]


@pytest.fixture(scope="module")
def seed_like_reduced(seed_like):
    case, fe = seed_like
    return reduce(fe)


@pytest.mark.parametrize("bit_force, inlet_velocity", SETPOINTS)
def test_reduced_stiffness_and_damping_pieces(
    seed_like, seed_like_reduced, bit_force, inlet_velocity
):
    """K_r(f_c, U) = phi^T K_sys(f_c, U) phi and C_r = phi^T (alpha M_tot + beta K_sys + C_f(U))
    phi + C_rigid at setpoints away from the reference (docs/model.md section 7), to 1e-9 of the
    largest entry (the pieces are exact polynomials in f_c and U; round-off of the projection).
    C_rigid is c_1 / m on the axial and c_2 / J on the torsional rigid mode (mass-normalised rigid
    modes have phi_bit^2 = 1 / m and 1 / J)."""
    case, fe = seed_like
    red = seed_like_reduced
    assert (red.reference_bit_force, red.reference_inlet_velocity) != (bit_force, inlet_velocity)
    phi = red.phi
    K_sys, M_tot = system_matrices(fe, bit_force, inlet_velocity)
    K_direct = phi.T @ (K_sys @ phi)
    Kr = red.stiffness(bit_force, inlet_velocity)
    assert np.abs(Kr - K_direct).max() < 1e-9 * np.abs(K_direct).max()
    np.testing.assert_allclose(red.mass, np.eye(red.n_modes), atol=1e-9)

    d = case.damping
    Cf = fe.fluid_damping(fe.fluid(inlet_velocity))
    C_full = d.rayleigh_mass * M_tot + d.rayleigh_stiffness * K_sys + Cf
    mass_axial = sum(s.material.density * s.area * s.length for s in case.sections)
    inertia_torsion = sum(s.material.density * s.polar_inertia * s.length for s in case.sections)
    c_rigid = np.zeros(red.n_modes)
    for j, (t, direction) in enumerate(zip(red.types, red.directions, strict=True)):
        if t == "rigid":
            c_rigid[j] = (
                d.rigid_axial / mass_axial
                if direction == "axial"
                else d.rigid_torsional / inertia_torsion
            )
    C_direct = phi.T @ (C_full @ phi) + np.diag(c_rigid)
    Cr = red.damping(bit_force, inlet_velocity)
    assert np.abs(Cr - C_direct).max() < 1e-9 * np.abs(C_direct).max()


# -- 9. prestress -----------------------------------------------------------------------------
def seed_case(pipe_elements: int = 42, collar_elements: int = 14) -> Case:
    """The seed string of docs/model.md section 1 (1400 m pipe + 200 m collar)."""
    return seed_like_case(
        pipe_elements=pipe_elements,
        collar_elements=collar_elements,
        pipe_length=1400.0,
        collar_length=200.0,
        bit_force=100e3,
    )


@pytest.mark.parametrize("inlet_velocity", [1.5, 3.0])
def test_prestress_with_flow(inlet_velocity):
    """Two sections with flow (docs/model.md section 5):

    - the top reaction of the FE static solution equals hook_load (1e-9 relative): the FE load
      vector and the integrated N_eff -> N_true agree;
    - E A du/dx per element equals the true axial force at its midpoint (mean of its two ends,
      N_true is linear on an element) to 1e-8 of max |N_true|: linear elements with consistent
      loads are exact at the nodes for a 1D bar, so only round-off remains (the error is scaled
      by max |N_true| because N_true changes sign in the collar);
    - N_eff at the bit is -f_c.
    """
    case = seed_case()
    fe = assemble(case)
    f_c = case.operating_point.bit_force
    fluid = fe.fluid(inlet_velocity)
    u, top_reaction = static_solution(fe, f_c, fluid)
    hl = hook_load(fe, f_c, fluid)
    assert top_reaction == pytest.approx(hl, rel=1e-9)
    u_ax = u[fe.mesh.dofs(DOF.U)]
    ea = np.array([s.material.youngs_modulus * s.area for s in case.sections])
    force = ea[fe.mesh.element_section] * np.diff(u_ax) / fe.mesh.element_length
    n_true = true_axial_force(fe, f_c, fluid).mean(axis=1)
    assert np.abs(force - n_true).max() < 1e-8 * np.abs(n_true).max()
    assert effective_axial_force(fe, f_c, fluid)[-1] == pytest.approx(-f_c, rel=1e-12)


def test_prestress_without_flow():
    """No flow: N_eff falls by the buoyed weight (rho - rho_f) A g per metre in each section
    (1e-9), N_eff(L) = -f_c; the seed data give the steel weight in air 1163.4 kN and the model's
    weight (bit off bottom) 985.6 kN (docs/model.md section 5; 0.05 kN, the rounding of the quoted
    values)."""
    case = seed_case()
    fe = assemble(case)
    fluid = fe.fluid(0.0)
    f_c = case.operating_point.bit_force
    n_eff = effective_axial_force(fe, f_c, fluid)
    assert n_eff[-1] == pytest.approx(-f_c, rel=1e-12)
    slope = np.diff(n_eff) / fe.mesh.element_length
    rho_f, g = case.fluid.density, case.gravity
    buoyed = np.array([(s.material.density - rho_f) * s.area * g for s in case.sections])
    np.testing.assert_allclose(-slope, buoyed[fe.mesh.element_section], rtol=1e-9)
    assert steel_weight(fe) == pytest.approx(1163.4e3, abs=50.0)
    assert weight(fe, fluid) == pytest.approx(985.6e3, abs=50.0)
    u, top_reaction = static_solution(fe, f_c, fluid)
    assert top_reaction == pytest.approx(weight(fe, fluid) - f_c, rel=1e-9)
