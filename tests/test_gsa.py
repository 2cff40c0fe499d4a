"""Sensitivity studies of the dynamics (drillopt.uq.gsa) and ``drillopt sensitivity``."""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

from drillopt.cli.app import main
from drillopt.uq.gsa import (
    OUTPUTS,
    design_rows,
    load_sensitivity_study,
    output_values,
    run_sensitivity,
    sensitivity_study_from_dict,
)
from drillopt.uq.montecarlo import run_montecarlo
from drillopt.uq.sobol import sobol_design

STUDY = """\
name = "tiny"
case = "ritto2009"
samples = 8
seed = 3
outputs = ["mean_rop_m_per_h", "stick_slip_severity", "severe_stick_slip", "max_wob_over_critical"]
[simulation]
t_end = "0.4 s"
window = ["0.2 s", "0.4 s"]
[hook_load]
sigma = "5 kN"
[[uncertain]]
parameter = "formation_strength"
support = [0.8, 1.2]
[[uncertain]]
parameter = "contact_friction"
support = [0.0, 0.01]
"""


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("gsa") / "tiny.toml"
    p.write_text(STUDY)
    return p


@pytest.fixture(scope="module")
def tiny(study_file):
    study = load_sensitivity_study(study_file)
    return study, run_sensitivity(study, executor="serial")


def test_study_file_is_read_in_si(study_file):
    st = load_sensitivity_study(study_file)
    assert list(st.laws()) == ["hook_load", "formation_strength", "contact_friction"]
    assert st.sigma == pytest.approx(5e3)
    assert st.window == (0.2, 0.4) and st.options.t_end == pytest.approx(0.4)
    assert st.laws()["hook_load"].std == pytest.approx(5e3)
    assert st.laws()["hook_load"].mean == pytest.approx(st.montecarlo_study(None).mean_hook_load)


@pytest.mark.parametrize(
    ("patch", "match"),
    [
        ({"samples": 12}, "samples: got 12, expected a power of two >= 8"),
        ({"outputs": ["rop"]}, "outputs: got \\['rop'\\], expected names among"),
        ({"colour": 1}, "colour: unknown key"),
        ({"hook_load": {"sd": "5 kN"}}, "hook_load.sd: unknown key"),
        ({"uncertain": [{"parameter": "mud", "support": [0, 1]}]}, "uncertain\\[0\\].parameter"),
        ({"hook_load": {}, "uncertain": []}, "uncertain: got no input"),
        ({"setpoint": {"bit_force": "1 m"}}, "setpoint.bit_force"),
    ],
)
def test_bad_study_files_name_the_key(study_file, patch, match):
    import tomllib

    raw = tomllib.loads(study_file.read_text())
    raw.update(patch)
    with pytest.raises(ValueError, match=match):
        sensitivity_study_from_dict(raw)


def test_design_is_run_row_by_row(tiny):
    """The Monte Carlo study of the design runs exactly its points: W_0 and the inputs stored
    as the design gives them; the outputs are the stored metrics (the indicator of severe
    stick-slip is severity > 0.5; WOB over f_c,cr)."""
    study, res = tiny
    laws = study.laws()
    design = sobol_design(laws, study.samples, study.seed)
    rows = design_rows(study, design.points, list(laws))
    mc = study.montecarlo_study(design=rows)
    r = run_montecarlo(mc, executor="serial")
    np.testing.assert_array_equal(r.hook_load, design.points[:, 0])
    np.testing.assert_array_equal(r.group["input_formation_strength"][:], design.points[:, 1])
    vals = output_values(study, r)
    sev = np.asarray(r.group["metric_stick_slip_severity"][:])
    np.testing.assert_array_equal(vals["severe_stick_slip"], (sev > 0.5).astype(float))
    rop = np.asarray(r.group["metric_mean_rop_m_per_s"][:]) * 3600
    np.testing.assert_array_equal(vals["mean_rop_m_per_h"], rop)
    assert res.evaluations == design.evaluations == 8 * 5


def test_result_keys_and_ranking(tiny):
    """The JSON of the issue: outputs -> input -> first, first_ci, total, total_ci; samples and
    wall time. The formation strength (+-20 % on the cutting law) moves the mean ROP far more
    than the friction (out of contact in 0.4 s: no effect at all)."""
    study, res = tiny
    d = res.to_dict()
    assert d["samples"] == 40 and d["wall_time_s"] > 0
    rop = d["outputs"]["mean_rop_m_per_h"]
    assert set(rop) == {"hook_load", "formation_strength", "contact_friction"}
    for v in rop.values():
        assert set(v) >= {"first", "first_ci", "total", "total_ci"}
    assert rop["formation_strength"]["total"] > 0.3
    assert abs(rop["contact_friction"]["total"]) < 1e-6
    # severe stick-slip does not occur in 0.4 s from the seed's start: constant, no indices
    assert d["constant_outputs"] == {"severe_stick_slip": 0.0}
    json.dumps(d, allow_nan=False)


def test_cli_json_and_errors(study_file, capsys, tmp_path):
    code = main(["sensitivity", str(study_file), "--executor", "serial", "--json", "--quiet"])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {"outputs", "samples", "wall_time_s", "constant_outputs"}
    assert set(d["outputs"]) <= set(OUTPUTS)
    assert main(["sensitivity", str(study_file), "--samples", "10", "--quiet"]) == 2
    assert "--samples" in capsys.readouterr().err
    assert main(["sensitivity", str(tmp_path / "none.toml"), "--quiet"]) == 2
    assert "expected a sensitivity study file" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(
        STUDY
        + textwrap.dedent("""
        [[uncertain]]
        parameter = "eccentricity"
        support = ["0 mm", "1 kN"]
        """)
    )
    assert main(["sensitivity", str(bad), "--quiet"]) == 2
    assert "uncertain[2].support" in capsys.readouterr().err


def test_cli_store_resume_gives_the_same_indices(study_file, capsys, tmp_path):
    store = tmp_path / "s.zarr"
    args = ["sensitivity", str(study_file), "--executor", "serial", "--json", "--quiet"]
    assert main([*args, "--store", str(store)]) == 0
    a = json.loads(capsys.readouterr().out)
    assert main([*args, "--store", str(store), "--resume"]) == 0
    b = json.loads(capsys.readouterr().out)
    assert a["outputs"] == b["outputs"]


def test_von_mises_output_keeps_the_states(study_file):
    """Asking for the lateral stress turns the stresses on in the runs (and only then)."""
    import tomllib

    raw = tomllib.loads(study_file.read_text())
    assert not sensitivity_study_from_dict(raw).montecarlo_study(None).stresses
    raw["outputs"] = ["mean_rop_m_per_h", "max_von_mises_pa"]
    st = sensitivity_study_from_dict(raw)
    assert st.montecarlo_study(None).stresses
    assert "max_von_mises_pa" in OUTPUTS
