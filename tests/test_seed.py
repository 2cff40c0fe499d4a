"""The seed case (docs/model.md sections 1, 5, 7): reference numbers, analytic checks,
regression."""

import json
import pathlib

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import brentq

from drillopt.fe import DOF, assemble
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model, summarize
from drillopt.reduced.modes import basis_frequency_error

REFERENCE = pathlib.Path(__file__).parent / "data" / "ritto2009_reference.json"


@pytest.fixture(scope="module")
def seed():
    return load_case("ritto2009")


@pytest.fixture(scope="module")
def model(seed):
    return build_model(seed)


@pytest.fixture(scope="module")
def summary(model):
    return summarize(model)


def test_weights_match_spec(summary):
    # docs/model.md section 5: steel weight in air 1163.4 kN, buoyed weight 985.6 kN (no flow)
    assert summary.steel_weight_n / 1e3 == pytest.approx(1163.4, abs=0.05)
    assert summary.weight_no_flow_n / 1e3 == pytest.approx(985.6, abs=0.05)
    # buoyed weight is the steel weight times (1 - rho_f / rho), Archimedes
    assert summary.weight_no_flow_n == pytest.approx(
        summary.steel_weight_n * (1 - 1200 / 7850), rel=1e-12
    )


def test_hook_load_is_weight_minus_bit_force(seed, summary):
    assert summary.hook_load_n == pytest.approx(summary.weight_n - 100e3, rel=1e-12)
    # the annular flow's drag carries part of the string: less weight at the hook with flow
    assert summary.weight_n < summary.weight_no_flow_n


def test_critical_bit_force(seed, summary):
    # docs/model.md section 5: an Euler-Bernoulli check puts f_c,cr at about 103-105 kN
    assert 103e3 <= summary.critical_bit_force_no_flow_n <= 105e3
    eb = assemble(seed, shear=False)
    from drillopt.reduced.prestress import critical_bit_force

    f_eb = critical_bit_force(eb, eb.fluid(0.0))
    assert 103e3 <= f_eb <= 105e3
    # shear makes the Timoshenko string (slightly) softer
    assert summary.critical_bit_force_no_flow_n <= f_eb
    # flow lowers the limit (drag and momentum flux reduce the effective tension)
    assert summary.critical_bit_force_n < summary.critical_bit_force_no_flow_n
    # the seed's operating point (100 kN) sits below, but close to, the limit
    assert 100e3 < summary.critical_bit_force_n < 1.05 * 100e3


def _stepped_roots(seed, prop: str, speed: float, n: int) -> np.ndarray:
    """Free-free stepped rod / shaft: a1 tan(k L1) + a2 tan(k L2) = 0, k = omega / c."""
    p, d = seed.sections

    def g(w):
        k = w / speed
        return getattr(p, prop) * np.sin(k * p.length) * np.cos(k * d.length) + getattr(
            d, prop
        ) * np.sin(k * d.length) * np.cos(k * p.length)

    ws = np.linspace(1e-3, 2 * np.pi * 20, 400_001)
    v = g(ws)
    idx = np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:]))
    return np.array([brentq(g, ws[i], ws[i + 1]) for i in idx[:n]]) / (2 * np.pi)


def _leading_error(freq_hz: np.ndarray, speed: float, h: float) -> np.ndarray:
    """Leading relative frequency error of linear elements with consistent mass, (k h)^2 / 24."""
    k = 2 * np.pi * freq_hz / speed
    return (k * h) ** 2 / 24


def _axial_errors(seed, refine: int) -> tuple[np.ndarray, np.ndarray]:
    mat = seed.sections[0].material
    c = np.sqrt(mat.youngs_modulus / mat.density)
    exact = _stepped_roots(seed, "area", c, 5)
    s = summarize(build_model(seed.refined(refine)))
    fe_freq = np.array([m.frequency_hz for m in s.modes if m.type == "axial"][:5])
    h = max(sec.length / sec.elements for sec in seed.refined(refine).sections)
    return (fe_freq - exact) / exact, _leading_error(exact, c, h)


def _torsional_errors(seed, refine: int) -> tuple[np.ndarray, np.ndarray]:
    mat = seed.sections[0].material
    c = np.sqrt(mat.shear_modulus / mat.density)
    exact = _stepped_roots(seed, "polar_inertia", c, 5)
    fe = assemble(seed.refined(refine))
    d = fe.mesh.dofs(DOF.TX)
    lam = sla.eigh(fe.K[d][:, d].toarray(), fe.M[d][:, d].toarray(), eigvals_only=True)
    f = np.sqrt(np.abs(lam[1:6])) / (2 * np.pi)  # lam[0] is the rigid-body mode
    h = max(sec.length / sec.elements for sec in seed.refined(refine).sections)
    return (f - exact) / exact, _leading_error(exact, c, h)


@pytest.mark.parametrize("errors", [_axial_errors, _torsional_errors], ids=["axial", "torsion"])
def test_seed_string_against_stepped_rod_and_shaft(seed, errors):
    """Axial modes (no fluid or geometric term) and the torsional modes of K, M alone match the
    free-free stepped rod / shaft. Linear elements with consistent mass overestimate frequencies
    by (k h)^2 / 24 at leading order (h: the longest element): the errors stay positive, below
    that estimate (plus 5 % for higher-order terms) and fall by 4 per halving of h."""
    errs = []
    for refine in (1, 2, 4):
        err, bound = errors(seed, refine)
        assert np.all(err > 0)
        assert np.all(err < 1.05 * bound)
        errs.append(err)
    for coarse, fine in zip(errs[:-1], errs[1:], strict=True):
        assert np.all((coarse / fine > 3.8) & (coarse / fine < 4.2))
    assert errs[-1].max() < 3e-4


def test_basis_selection(summary):
    types = [m.type for m in summary.modes]
    assert summary.n_modes == 32
    assert types.count("rigid") == 2
    assert {m.direction for m in summary.modes if m.type == "rigid"} == {"axial", "torsional"}
    for t in ("axial", "torsional", "lateral"):
        assert types.count(t) == 10
    # lateral modes are dense at low frequency: the basis skips many of them
    # while keeping axial modes up to about 16 Hz
    assert max(m.frequency_hz for m in summary.modes if m.type == "lateral") < 0.2
    assert max(m.frequency_hz for m in summary.modes if m.type == "axial") > 15


def test_modes_are_pure_by_type(model):
    red = model.reduced
    assert np.all(red.shares.max(axis=1) > 1 - 1e-9)
    assert np.allclose(red.mass, np.eye(red.n_modes), atol=1e-12)


def test_fixed_basis_at_other_setpoints(model):
    """docs/model.md section 7: the fixed basis against a fresh eigen-solve at other setpoints.

    Axial and torsional frequencies barely depend on the setpoint; the lateral ones move with
    the bit force, and the first ten lateral modes of a fresh solve are not all in the span of
    the reference basis. Measured: max 2.2 % at 20 kN (lateral), < 1e-4 % at 100 kN.
    """
    err_far = basis_frequency_error(model.fe, model.reduced, 20e3, 0.5)
    err_flow = basis_frequency_error(model.fe, model.reduced, 100e3, 3.0)
    assert err_flow.max() < 1e-5
    assert err_far.max() < 0.03
    n_lat = 10
    assert err_far[n_lat:].max() < 1e-6  # sorted: lateral modes are the lowest ten


def test_regression_against_stored_reference(summary):
    ref = json.loads(REFERENCE.read_text())
    got = summary.to_dict()
    for key in ("n_elements", "n_dofs", "n_modes"):
        assert got[key] == ref[key]
    for key in (
        "steel_weight_n",
        "weight_n",
        "weight_no_flow_n",
        "hook_load_n",
        "critical_bit_force_n",
        "critical_bit_force_no_flow_n",
        "pump_pressure_pa",
    ):
        assert got[key] == pytest.approx(ref[key], rel=1e-9), key
    for m, r in zip(got["modes"], ref["modes"], strict=True):
        assert (m["type"], m["direction"]) == (r["type"], r["direction"])
        if m["type"] == "rigid":
            assert m["frequency_hz"] < 1e-3
        else:
            assert m["frequency_hz"] == pytest.approx(r["frequency_hz"], rel=1e-8)
