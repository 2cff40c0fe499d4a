"""Stresses along the string and fatigue (drillopt.lateral.stress, drillopt.lateral.fatigue)
against beam theory, the ASTM E1049-85 rainflow example and the S-N closed form."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from drillopt.fe.mesh import DOF, Mesh, build_mesh
from drillopt.io.case import Material, Section
from drillopt.io.casefile import load_case
from drillopt.lateral.fatigue import (
    SNCurve,
    damage_rate_per_hour,
    miner_damage,
    rainflow_cycles,
    turning_points,
)
from drillopt.lateral.stress import point_stresses, section_stresses, stress_points

STEEL = Material(youngs_modulus=2.1e11, density=7850.0, poisson_ratio=0.3, shear_factor=0.5)
#: 8 in x 2.8125 in collars, 9 m long, 6 elements (a cantilever stubby enough for shear to matter)
COLLAR = Section("collar", 9.0, 0.2032, 0.0714, 6, STEEL)


def _mesh(section: Section) -> Mesh:
    n = section.elements
    return Mesh(
        x=np.linspace(0.0, section.length, n + 1),
        element_section=np.zeros(n, int),
        sections=(section,),
    )


def test_cantilever_bending_stress_against_beam_theory():
    """A Timoshenko cantilever (clamped at x = 0) under a tip load P in y: the exact deflection
    v = P/(EI) (L x^2/2 - x^3/6) + P x/(k_s G A) and section rotation theta_z = P/(EI)
    (L x - x^2/2) at the nodes give, through the element shape functions (exact for this cubic /
    quadratic field), the moment P (L - x) and the bending stress P (L - x) r_o / I at every
    stress point, to round-off."""
    s, P = COLLAR, 50e3
    mesh = _mesh(s)
    m = s.material
    EI, kGA, L = m.youngs_modulus * s.inertia, m.shear_factor * m.shear_modulus * s.area, s.length
    q = np.zeros(mesh.n_dofs)
    x = mesh.x
    q[mesh.dofs(DOF.V)] = P / EI * (L * x**2 / 2 - x**3 / 6) + P * x / kGA
    q[mesh.dofs(DOF.TZ)] = P / EI * (L * x - x**2 / 2)
    pts = stress_points(mesh)
    out = point_stresses(pts, q)
    expected = P * (L - pts.x) * (s.outer_diameter / 2) / s.inertia
    scale = P * L * (s.outer_diameter / 2) / s.inertia
    np.testing.assert_allclose(out["moment"], P * (L - pts.x), rtol=0, atol=1e-9 * P * L)
    np.testing.assert_allclose(out["bending"], expected, rtol=0, atol=1e-9 * scale)
    assert np.all(out["shear"] == 0) and np.all(out["axial"] == 0)
    # the same in the x-z plane (w, theta_y = -w' for Euler-Bernoulli): the resultant is the same
    q2 = np.zeros(mesh.n_dofs)
    q2[mesh.dofs(DOF.W)] = q[mesh.dofs(DOF.V)]
    q2[mesh.dofs(DOF.TY)] = -q[mesh.dofs(DOF.TZ)]
    np.testing.assert_allclose(point_stresses(pts, q2)["bending"], expected, atol=1e-9 * scale)
    # Euler-Bernoulli interpolation on the Timoshenko field is not exact (a check that can fail)
    eb = point_stresses(stress_points(mesh, shear=False), q)["bending"]
    assert np.abs(eb - expected).max() > 1e-6 * scale


def test_pure_torsion_shear_and_von_mises():
    """A twist theta_x = T x / (G I_p): tau = T r_o / I_p at every point, von Mises sqrt(3) tau;
    with an axial prestress N_0 added, von Mises sqrt((N_0/A)^2 + 3 tau^2)."""
    s, T = COLLAR, 20e3
    mesh = _mesh(s)
    q = np.zeros(mesh.n_dofs)
    q[mesh.dofs(DOF.TX)] = T * mesh.x / (s.material.shear_modulus * s.polar_inertia)
    pts = stress_points(mesh)
    out = point_stresses(pts, q)
    tau = T * (s.outer_diameter / 2) / s.polar_inertia
    np.testing.assert_allclose(out["shear"], tau, rtol=1e-12)
    np.testing.assert_allclose(out["von_mises"], math.sqrt(3) * tau, rtol=1e-12)
    n0 = np.full(pts.size, 300e3)
    out = point_stresses(pts, q, prestress=n0, scf=1.5)
    sa = 1.5 * 300e3 / s.area
    np.testing.assert_allclose(out["von_mises"], np.hypot(sa, math.sqrt(3) * 1.5 * tau), rtol=1e-12)


def test_von_mises_is_the_worst_point_of_the_circumference():
    """The closed form sqrt((|s_a| + s_b)^2 + 3 tau^2) equals the largest von Mises stress over
    the circumference, sigma(phi) = s_a + s_b cos(phi), found by brute force."""
    rng = np.random.default_rng(7)
    s = COLLAR
    for _ in range(20):
        N, T, M = rng.normal(0, 5e5), rng.normal(0, 3e4), abs(rng.normal(0, 5e4))
        r = section_stresses(N, T, M, s.area, s.inertia, s.polar_inertia, s.outer_diameter / 2)
        phi = np.linspace(0, 2 * np.pi, 20001)
        sig = r["axial"] + r["bending"] * np.cos(phi)
        brute = np.sqrt(sig**2 + 3 * r["shear"] ** 2).max()
        assert r["von_mises"] == pytest.approx(brute, rel=1e-9)


def test_stress_points_of_the_seed_mesh():
    """Two points per element, at its nodes; the section constants follow the sections."""
    case = load_case("ritto2009")
    mesh = build_mesh(case)
    pts = stress_points(mesh)
    assert pts.size == 2 * mesh.n_elements
    np.testing.assert_array_equal(pts.x, mesh.x[pts.node])
    collar = case.sections[-1]
    assert pts.outer_radius[-1] == collar.outer_diameter / 2
    assert pts.area[0] == case.sections[0].area


def test_rainflow_on_the_astm_e1049_example():
    """ASTM E1049-85 section 5.4.4 (its figure 6): the history -2, 1, -3, 5, -1, 3, -4, 4, -2
    counts ranges 3 (0.5), 4 (1.5), 6 (0.5), 8 (1.0) and 9 (0.5)."""
    ranges, _, counts = rainflow_cycles(np.array([-2, 1, -3, 5, -1, 3, -4, 4, -2], float))
    table = defaultdict(float)
    for r, c in zip(ranges, counts, strict=True):
        table[float(r)] += float(c)
    assert dict(table) == {3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5}


@pytest.mark.parametrize("kind", ["noise", "plateaus", "rotating bending", "monotone", "short"])
def test_counting_the_turning_points_gives_the_cycles_of_the_whole_history(kind):
    """rainflow_cycles counts on turning_points(y): the same ranges, means and counts, in the
    same order, as the rainflow package on the whole history (its own reversals), for noise,
    histories with repeated values and flat runs (integers), a rotating bending stress with
    vibration, a monotone ramp and histories of 1 to 3 samples."""
    import rainflow

    rng = np.random.default_rng(13)
    t = np.linspace(0.0, 20.0, 10_001)
    histories = {
        "noise": [rng.normal(size=n) for n in (4, 50, 2000)],
        "plateaus": [np.round(rng.normal(scale=2.0, size=n)) for n in (5, 60, 3000)]
        + [np.array([0.0, 0.0, 1.0, 1.0, 1.0, -2.0, -2.0, 3.0, 3.0])],
        "rotating bending": [
            2e7 * np.sin(2 * np.pi * 2.5 * t) + 3e6 * np.sin(2 * np.pi * 31.0 * t) + 1e8
        ],
        "monotone": [np.linspace(-1.0, 1.0, 100), np.linspace(1.0, -1.0, 7)],
        "short": [np.array([1.0]), np.array([1.0, 2.0]), np.array([2.0, 1.0, 3.0])],
    }[kind]
    for y in histories:
        want = [c[:3] for c in rainflow.extract_cycles(y)]
        got = list(zip(*rainflow_cycles(y), strict=True))
        assert len(got) == len(want), (len(got), len(want))
        for a, b in zip(got, want, strict=True):
            assert tuple(map(float, a)) == tuple(map(float, b))
    tp = turning_points(histories[-1])
    assert tp[0] == histories[-1][0] and tp[-1] == histories[-1][-1]
    if kind == "rotating bending":
        # two turning points per period of the 31 Hz vibration over 20 s (and the ends): 1242
        # of the 10 001 samples, what makes the counting cheaper
        assert tp.size <= 2 * 31 * 20 + 2


@pytest.mark.parametrize("amplitude_mpa", [80.0, 25.0])
def test_miner_damage_of_a_constant_amplitude_signal(amplitude_mpa):
    """k cycles of amplitude S_a: D = k / N(2 S_a) with N = a S^-m of the branch the range
    falls on (80 MPa: range 160 MPa, above the B1 knee at 107 MPa; 25 MPa: below it)."""
    k, sa = 200, amplitude_mpa * 1e6
    t = np.linspace(0, k, 40 * k + 1)
    signal = 3e6 + sa * np.cos(2 * np.pi * t)  # from a peak to a peak; the mean does not count
    ranges, _, counts = rainflow_cycles(signal)
    assert counts.sum() == pytest.approx(k, abs=0.5)
    np.testing.assert_allclose(ranges, 2 * sa, rtol=1e-12)  # the peaks are samples
    curve = SNCurve()
    s = 2 * amplitude_mpa
    log_a, m = (
        (curve.log_a1, curve.m1) if s * 1e6 >= curve.knee_range_pa else (curve.log_a2, curve.m2)
    )
    expected = counts.sum() / (10**log_a * s ** (-m))
    assert miner_damage(signal) == pytest.approx(expected, rel=1e-9)
    # a stress-concentration factor k_t multiplies the damage by k_t^m on one branch
    assert miner_damage(signal, scf=1.1) > miner_damage(signal)
    assert damage_rate_per_hour(signal, 3600.0) == pytest.approx(miner_damage(signal))


def test_default_sn_curve_is_continuous_at_its_knee():
    """DNV-RP-C203 B1's two published branches meet at the knee within their rounding."""
    c = SNCurve()
    s = c.knee_range_pa
    assert s / 1e6 == pytest.approx(106.97, abs=0.01)
    upper = 10**c.log_a1 * (s / 1e6) ** (-c.m1)
    lower = 10**c.log_a2 * (s / 1e6) ** (-c.m2)
    assert upper == pytest.approx(1e7, rel=1e-9)
    assert lower == pytest.approx(upper, rel=2e-3)
    with pytest.raises(ValueError, match="m1"):
        SNCurve(m1=-1.0)


@pytest.fixture(scope="module")
def seed_run():
    from drillopt.dynamics.simulation import simulate
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.reduced.model import build_model

    case = load_case("ritto2009_unbalanced")
    model = build_model(case)
    res = simulate(case, DynamicsOptions(t_end=0.6), model=model, keep_states=True)
    return res, model


def test_run_stresses_equal_the_full_fe_stresses(seed_run):
    """run_stresses (strain rows on the basis, the modal coordinates) equals point_stresses of
    the full FE displacements phi q(t) with the true axial force of the prestress, sample by
    sample; the largest stresses over the window are their maxima."""
    from drillopt.fe.fluid import fluid_state
    from drillopt.lateral.stress import run_stresses
    from drillopt.reduced.prestress import true_axial_force

    res, model = seed_run
    out = run_stresses(res, model, window=(0.3, 0.6), nodes=(42,), scf=1.2)
    fe = model.fe
    sel = (res.time >= 0.3 - 1e-12) & (res.time <= 0.6 + 1e-12)
    q_full = model.reduced.phi @ np.asarray(res["q"])[sel].T
    n_true = true_axial_force(fe, res.attrs["bit_force_n"], fluid_state(fe.case, fe.mesh, 1.5))
    full = point_stresses(stress_points(fe.mesh), q_full, prestress=n_true.ravel(), scf=1.2)
    vm = full["von_mises"]
    np.testing.assert_allclose(out.max_von_mises, vm.max(axis=1), rtol=1e-10)
    np.testing.assert_allclose(out.max_bending, full["bending"].max(axis=1), rtol=1e-10, atol=1.0)
    assert out.max_bending.max() > 1e5  # the unbalance bends the collars (not vacuous)
    s = out.series[42]
    assert s["von_mises"].shape == s["time"].shape == (int(sel.sum()),)
    summary = out.summary()
    assert set(summary) == {
        "max_von_mises_pa",
        "max_von_mises_x_m",
        "fatigue_damage_per_hour",
        "fatigue_hot_spot_x_m",
    }
    assert summary["max_von_mises_pa"] == vm.max()
    assert summary["fatigue_damage_per_hour"] > 0


def test_run_stresses_needs_the_states(seed_run):
    from drillopt.lateral.stress import run_stresses

    res, model = seed_run
    with pytest.raises(ValueError, match="keep_states"):
        run_stresses(type(res)(res.dataset.drop_vars("q"), res.attrs), model)
    with pytest.raises(ValueError, match="scf"):
        run_stresses(res, model, scf=0.5)


def test_the_cases_fatigue_table_sets_the_factor_and_the_curve(seed_run):
    """A case's [fatigue] k_t and S-N curve are run_stresses' defaults: k_t scales every stress
    (von Mises exactly k_t times), the curve the damage; explicit arguments override them; the
    table round-trips through a case file and is checked."""
    import dataclasses

    from drillopt.io.case import Fatigue
    from drillopt.io.casefile import CaseError, case_to_dict
    from drillopt.lateral.stress import case_curve, run_stresses

    res, model = seed_run
    plain = run_stresses(res, model)
    assert plain.scf == 1.0 and plain.curve == SNCurve().name  # the defaults: k_t 1, DNV B1
    steep = Fatigue(scf=1.5, log_a2=16.146, m1=3.0, curve="a steeper test curve")
    other = dataclasses.replace(model, case=dataclasses.replace(model.case, fatigue=steep))
    out = run_stresses(res, other)
    assert out.scf == 1.5 and out.curve == "a steeper test curve"
    np.testing.assert_allclose(out.max_von_mises, 1.5 * plain.max_von_mises, rtol=1e-14)
    by_hand = run_stresses(res, model, scf=1.5, curve=case_curve(other.case))
    np.testing.assert_array_equal(out.damage_per_hour, by_hand.damage_per_hour)
    # k_t alone: every range of this run is below the knee (N = a2 S^-5 there), so Miner's
    # damage is k_t^5 times the plain tube's at every point, and a2 ten times smaller makes it
    # ten times larger again
    only_kt = dataclasses.replace(model.case, fatigue=Fatigue(scf=1.5))
    scaled = run_stresses(res, dataclasses.replace(model, case=only_kt))
    hit = plain.damage_per_hour > 0
    assert hit.sum() > 10
    np.testing.assert_allclose(
        scaled.damage_per_hour[hit], 1.5**5 * plain.damage_per_hour[hit], rtol=1e-9
    )
    np.testing.assert_allclose(
        out.damage_per_hour[hit], 10 * scaled.damage_per_hour[hit], rtol=1e-9
    )
    assert np.array_equal(run_stresses(res, other, scf=1.0).max_von_mises, plain.max_von_mises)
    data = case_to_dict(other.case)
    assert data["fatigue"]["scf"] == 1.5 and data["fatigue"]["log_a2"] == 16.146
    assert load_case(data).fatigue == steep
    data["fatigue"]["scf"] = 0.8
    with pytest.raises(CaseError, match="fatigue.scf: got 0.8"):
        load_case(data)
    assert "fatigue" not in case_to_dict(model.case)  # the defaults are not written
