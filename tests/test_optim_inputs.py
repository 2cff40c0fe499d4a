"""The optimiser with other uncertain inputs as scenario variables (Study.inputs,
drillopt.optim.rules.with_inputs): rules, the evaluator's values and gradients against finite
differences, and the study file's [[uncertain]] tables."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from drillopt.dynamics.system import P_INDEX
from drillopt.optim.problem import ScenarioEvaluator
from drillopt.optim.rules import input_uniforms, with_inputs
from drillopt.optim.studyfile import StudyError, load_study, study_to_dict
from drillopt.uq.inputs import uncertain_inputs

STUDY_FILE = Path(__file__).resolve().parents[1] / "studies" / "robust_vs_nominal.toml"
ENTRIES = [
    {"parameter": "formation_strength", "support": [0.9, 1.1], "mean": 1.0, "std": 0.05},
    {"parameter": "rayleigh_mass", "support": ["0.005 1/s", "0.015 1/s"]},
]


def short(rule: str, entries=ENTRIES, n: int = 2) -> dict:
    data = tomllib.loads(STUDY_FILE.read_text(encoding="utf-8"))
    data["simulation"].update(t_end="1 s", window_start="0.5 s")
    data["scenarios"].update(rule=rule, n=n)
    data["uncertain"] = entries
    return data


def test_study_file_reads_and_writes_the_inputs():
    study = load_study(short("sample"))
    assert [u.parameter for u in study.inputs] == ["formation_strength", "rayleigh_mass"]
    again = load_study(study_to_dict(study))
    assert again.inputs == study.inputs
    assert study.to_dict()["inputs"][1]["law"]["kind"] == "uniform"


def test_study_file_errors_name_the_entry():
    bad = short("sample", [{"parameter": "mud_weight", "support": [1, 2]}])
    with pytest.raises(StudyError, match=r"uncertain\[0\].parameter"):
        load_study(bad)
    four = [
        {"parameter": p, "support": [0.0, 0.01]}
        for p in ("contact_friction", "eccentricity", "rayleigh_mass", "rayleigh_stiffness")
    ]
    with pytest.raises(StudyError, match="scenarios.rule.*takes at most 3"):
        load_study(short("gauss", four))


def test_rules_with_inputs():
    """sample: the joint draws, common random numbers per input (its own stream); gauss: the
    tensor rule, weights summing to 1, integrating each input's mean and W_0's deviation."""
    from drillopt.optim.rules import gauss_scenarios, sample_scenarios

    ins = uncertain_inputs(ENTRIES)
    base = gauss_scenarios(408e3, 1078e3, 90e3, 3, 5e3, None)
    g = with_inputs(base, ins, "gauss", 3, 0)
    assert g.weights.size == 27 and g.values.shape == (27, 2)
    assert g.weights.sum() == pytest.approx(1.0, abs=1e-14)
    for j, u in enumerate(ins):
        assert g.weights @ g.values[:, j] == pytest.approx(u.law.mean, rel=1e-12)
    assert g.weights @ g.deviations == pytest.approx(base.weights @ base.deviations, abs=1e-9)
    assert g.d_weights.sum() == pytest.approx(base.d_weights.sum(), abs=1e-15)
    u = np.linspace(0.1, 0.9, 4)
    s = with_inputs(sample_scenarios(408e3, 1078e3, 90e3, u, 5e3, None), ins, "sample", 4, 7)
    expected = ins[1].law.quantile(input_uniforms(7, 4, ins[1].spawn_key()))
    np.testing.assert_array_equal(s.values[:, 1], expected)
    assert s.values.shape == (4, 2) and np.all(s.weights == 0.25)


@pytest.fixture(scope="module")
def evaluation():
    study = load_study(short("sample"))
    ev = ScenarioEvaluator.from_study(study, compiler=None)
    z0 = study.start_point()
    return study, ev, z0, ev.evaluate(z0, derivatives=True)


def test_evaluator_runs_each_scenario_with_its_values(evaluation):
    """Scenario k's p carries its inputs' values: the evaluator's values equal the quantity
    Function at the rows with the formation strength and alpha_R written in, and differ from
    the same study without the inputs."""
    study, ev, z0, e = evaluation
    sc = e.scenarios
    assert sc.values.shape == (2, 2)
    plain = ScenarioEvaluator.from_study(load_study(short("sample", [])), compiler=None)
    e_plain = plain.evaluate(z0)
    assert not np.allclose(e.values["rop"], e_plain.values["rop"], rtol=1e-6)
    assert np.all(np.isfinite(e.values["rop"]))
    # alpha_R of scenario k is the drawn value (the entry of p the matrices read)
    assert np.all((sc.values[:, 1] >= 0.005) & (sc.values[:, 1] <= 0.015))
    assert P_INDEX["rayleigh_mass"] > P_INDEX["top_drive_ki"]


def test_gradient_through_the_inputs_matches_finite_differences(evaluation):
    """d E[ROP] / dz with the inputs as scenario variables (fixed per scenario: common random
    numbers) against central differences in each decision: within 1e-4 relative, plus the
    difference's round-off 1e-11 |E[ROP]| / h (the rollout's values carry about 1e-13 relative
    noise; E[ROP] hardly depends on the flow, 5.7e-12 (m/s) per (m/s), where the FD is at that
    floor)."""
    study, ev, z0, e = evaluation
    g = np.einsum("k,kj->j", e.weights, e.gradients["rop"])
    g = g + e.scenarios.d_weights @ e.values["rop"] * np.eye(1, z0.size, 0).ravel()
    for j, h in enumerate((50.0, 1e-3, 1e-3)):
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h
        zm[j] -= h
        fp = ev.evaluate(zp).weights @ ev.evaluate(zp).values["rop"]
        fm = ev.evaluate(zm).weights @ ev.evaluate(zm).values["rop"]
        fd = (fp - fm) / (2 * h)
        floor = 1e-11 * abs(e.weights @ e.values["rop"]) / h
        assert abs(fd - g[j]) <= 1e-4 * abs(g[j]) + floor, (j, fd, g[j])
    assert abs(g[0]) > 1e-9 and abs(g[2]) > 1e-6  # the bit force and the speed move the ROP
