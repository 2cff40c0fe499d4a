"""studies/fixed_basis_inputs.py (issue 14 item 1): the matrix parameters of p on the fixed basis.

The Rayleigh coefficients are exact on the fixed basis (C of the dynamics' setup Function with
alpha, beta in p equals a rebuilt model's to 1e-12); the stabilizers' stiffness factor s = 2 on
the seed's fixed basis gives lateral frequencies within 5e-4 of the full FE model's at 2 k_stab
(measured 1.6e-4, an upper bound as Rayleigh-Ritz says, and half the stabilizer's strain-energy
share times (s - 1)^2 / s); the script's tables without the runs. The dynamics (a short run at
s = 2, fixed against rebuilt) are in the slow tier.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "studies" / "fixed_basis_inputs.py"
#: the bound of the frequency test at s = 2 (measured: 1.60e-4 on the first lateral pair)
FREQUENCY_BOUND_S2 = 5e-4


@pytest.fixture(scope="module")
def study():
    spec = importlib.util.spec_from_file_location("fixed_basis_inputs_study", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def seed_case():
    from drillopt.api.cases import load_case

    return load_case("ritto2009")


def test_rayleigh_coefficients_are_exact_on_the_fixed_basis(study, seed_case):
    ray = study.rayleigh_check(seed_case, 0.05, 2e-3)
    assert ray["C_rel_error"] <= 1e-12
    assert ray["C_reduced_model_rel_error"] <= 1e-12
    assert ray["K_rel_error"] <= 1e-12
    assert ray["phi_max_abs_difference"] <= 1e-12  # the basis does not depend on the damping
    assert ray["C_change_rel"] > 0.1  # the coefficients did move C


def test_stabilizer_factor_two_on_the_fixed_basis_frequencies(study, seed_case):
    freq = study.frequency_rows(seed_case, (2.0,))
    (row,) = freq["per_factor"]
    assert row["stiffness_n_per_m"] == pytest.approx(35e6)
    # the measured fixed-basis error, under the stated bound and not zero
    assert 1e-5 < row["max_err_fixed_vs_full"] < FREQUENCY_BOUND_S2
    # the rebuilt reduced model reproduces the full FE modes it was built from
    assert row["max_err_rebuilt_vs_full"] < 1e-9
    assert row["max_err_fixed_vs_rebuilt"] == pytest.approx(row["max_err_fixed_vs_full"], 1e-6)
    # Rayleigh-Ritz: the fixed basis' frequencies bound the full ones from above
    assert row["min_fixed_minus_full_rel"] > -1e-10
    # the near-pinned stabilizer: error = share / 2 (s - 1)^2 / s for each pair
    share = np.array(freq["stabilizer_energy_share"])
    errs = np.array([r["err_fixed_vs_full"] for r in freq["rows"]])
    np.testing.assert_allclose(errs, share / 2 * (2 - 1) ** 2 / 2, rtol=0.05)
    # the matrix of the eigenproblem is the dynamics' K with s = 2 in p
    assert study.setup_stiffness_check(seed_case, (2.0,))["2"] <= 1e-12


def test_the_script_writes_its_tables_without_the_runs(study, tmp_path):
    assert study.main(["--no-dynamics", "--factors", "0.5", "2", "--out-dir", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [r["factor"] for r in summary["frequencies"]["per_factor"]] == [0.5, 2.0]
    assert summary["frequencies_collars"]["lateral_selection"] == "collars"
    assert "dynamics" not in summary
    text = (tmp_path / "report.md").read_text()
    assert "Rayleigh coefficients: exact" in text and "| 2 | 35 | 1 |" in text


@pytest.mark.slow
@pytest.mark.usefixtures("private_codegen_cache")
def test_dynamics_at_factor_two_fixed_against_rebuilt(study):
    from drillopt.api.cases import load_case

    dyn = study.dynamics_rows(load_case("ritto2009_unbalanced"), (2.0,), 2.0, 1e-3, 3)
    (row,) = dyn["rows"]
    m = row["metrics"]
    assert set(study.METRICS) <= set(m)
    # the axial-torsional metrics barely see the stabilizer: the fixed basis is within 1e-3
    for k in ("mean_rop_m_per_h", "stick_slip_severity"):
        assert abs(m[k]["rel_error"]) < 1e-3
    assert all(np.isfinite(v["fixed"]) and np.isfinite(v["rebuilt"]) for v in m.values())
