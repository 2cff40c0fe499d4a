"""studies/rig_limits.py and .toml (issue 13 item 7; docs/optimization.md "The rig's limits set
the speed"): the study file loads with its light rig and every limit it names; the script's
``--quick`` run (1.5 s runs, 2 scenarios, 8 COBYQA evaluations, CasADi's virtual machine) writes
its table, figures and a plain-data JSON whose optima report their active limits; its output
folder is checked before any work. The full study is the slow test."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "studies" / "rig_limits.py"
STUDY = ROOT / "studies" / "rig_limits.toml"
ON = (
    "stick_slip",
    "buckling",
    "hole_cleaning",
    "top_drive_torque",
    "top_drive_power",
    "von_mises",
    "fatigue",
)


def _script(path: Path = SCRIPT, name: str = "rig_limits_study"):
    """A study script loaded as a module (studies/ is not a package)."""
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_study_file_has_the_light_rig_and_every_limit():
    from drillopt.optim.studyfile import load_study

    s = load_study(STUDY)
    assert s.case.rig.rated_power == pytest.approx(100 * 745.69987158227022)  # 100 hp
    assert s.case.rig.rated_torque == pytest.approx(10e3)
    assert s.case.excitation.eccentricity == pytest.approx(5e-3)
    assert s.case.basis.lateral_selection == "collars"
    assert not s.case.model.nonlinear_forces
    assert {lim.name for lim in s.enabled_limits()} == set(ON)
    assert s.limit("von_mises").max == pytest.approx(517e6)
    fat = s.limit("fatigue")
    assert (fat.form, fat.scf) == ("cvar", 1.0)
    assert fat.max == pytest.approx(1e-4 / 3600)


def test_an_output_folder_that_is_a_file_is_refused_before_any_work(tmp_path):
    from drillopt.io.units import UnitError

    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(UnitError, match="--out"):
        _script().main(["--quick", "--out", str(blocker / "out")])


def _check_summary(out: Path, quick: bool) -> dict:
    for name in ("summary.json", "table.md", "map.png", "rpm_line.png", "campbell.png"):
        assert (out / name).is_file(), name
    data = json.loads((out / "summary.json").read_text())
    assert data["quick"] is quick
    assert data["solver"] == "cobyqa"
    for p in ("nominal", "robust"):
        entry = data["compare"][p]
        rep = entry["in_sample"]
        # the active limits: named, those of the report within ACTIVE_TOL of their bound
        assert entry["active_limits"] == data["active_limits"][p]
        assert entry["active_limits"] == [n for n, v in rep["limits"].items() if v["active"]]
        assert set(rep["limits"]) == set(ON)
        assert set(data["limits"][p]) == set(ON)
        for lim in data["limits"][p].values():
            assert {"label", "unit", "value", "bound", "constraint_value", "active"} <= set(lim)
        oos = entry["out_of_sample"]
        assert oos["completed"] == oos["samples"]
        assert oos["max_contact_force_n"] >= 0
        assert oos["max_fatigue_damage_per_hour"] > 0 and 0 <= oos["p_fatigue"] <= 1
        assert oos["max_von_mises_pa"] > 0 and 0 <= oos["p_von_mises"] <= 1
        line = data["rpm_lines"][p]
        assert len(line["rpm"]) == len(line["expected_rop_m_per_h"]) >= 3
        assert set(line["constraint_values"]) == set(ON)
        assert isinstance(data["why_rpm"][p], str) and p in data["why_rpm"][p]
    rates = data["marginal_rates_robust"]
    assert {"per_kn_of_bit_force", "per_rpm"} <= set(rates)
    assert len(data["map"]["mean_rop_m_per_h"]) == len(data["map"]["bit_force_kn"])
    assert data["campbell"]["rpm"][0] == 0
    assert data["wall_times"]["total_s"] > 0
    assert "active limits" in (out / "table.md").read_text()
    return data


@pytest.mark.slow  # a study run (about 12 s): the slow tier, with the full study
def test_the_quick_run_reports_the_active_limits(tmp_path):
    out = tmp_path / "rig"
    assert _script().main(["--quick", "--out", str(out)]) == 0
    data = _check_summary(out, quick=True)
    assert data["nonlinear_check"] is None  # not in the quick run


@pytest.mark.slow
def test_the_full_study(tmp_path):
    """The study as docs/optimization.md reports it (337 s on 2 cores with a cold code cache,
    about 280 s warm)."""
    out = tmp_path / "rig"
    assert _script().main(["--out", str(out), "--workers", "2"]) == 0
    data = _check_summary(out, quick=False)
    for p in ("nominal", "robust"):
        assert data["compare"][p]["solver_success"], data["compare"][p]["solver_status"]
    checks = data["nonlinear_check"]
    assert checks and all("relative_change" in row for row in checks.values())


NONLINEAR_SCRIPT = ROOT / "studies" / "rig_limits_nonlinear.py"


def _nonlinear_script():
    return _script(NONLINEAR_SCRIPT, "rig_limits_nonlinear_study")


def test_the_nonlinear_variant_changes_only_the_forces():
    """studies/rig_limits_nonlinear.py solves the same study with the case's
    model.nonlinear_forces on: nothing else of the study changes, and its simulations take the
    nonlinear forces."""
    import dataclasses

    from drillopt.optim.studyfile import load_study

    s = load_study(STUDY)
    nl = _nonlinear_script().with_nonlinear_forces(s)
    assert nl.case.model.nonlinear_forces and not s.case.model.nonlinear_forces
    back = dataclasses.replace(
        nl.case, model=dataclasses.replace(nl.case.model, nonlinear_forces=False)
    )
    assert back == s.case
    assert dataclasses.replace(nl, case=s.case) == s
    from drillopt.dynamics.system import reduced_system
    from drillopt.optim.problem import study_model

    assert reduced_system(nl.case, study_model(s).reduced, nl.dynamics_options()).options.nonlinear


@pytest.mark.slow  # a study run (about 3 minutes, the nonlinear forces compiled)
def test_the_nonlinear_quick_run(tmp_path):
    out = tmp_path / "nl"
    assert _nonlinear_script().main(["--quick", "--out", str(out)]) == 0
    data = json.loads((out / "summary.json").read_text())
    assert data["nonlinear_forces"] is True and data["problems"] == ["nominal", "robust"]
    for p in ("nominal", "robust"):
        entry = data["compare"][p]
        assert set(entry["in_sample"]["limits"]) == set(ON)
        assert entry["out_of_sample"]["completed"] == entry["out_of_sample"]["samples"]
    assert "active limits" in (out / "table.md").read_text()


def test_the_scenarios_option_gives_a_rule_or_a_clear_error():
    """``--scenarios RULE:N[:SEED]``: the seed of the study's rule when not given; a bad rule, a
    count below 1 or a text that is not RULE:N names the option, the value and the form."""
    from drillopt.optim.study import ScenarioRule

    nl = _nonlinear_script()
    default = ScenarioRule("gauss", 5, 1)
    assert nl.parse_scenarios("sample:20", default) == ScenarioRule("sample", 20, 1)
    assert nl.parse_scenarios("sample:8:3", default) == ScenarioRule("sample", 8, 3)
    for bad in ("sample", "sample:x", "halton:4", "sample:0", "sample:4:-1", "sample:4:1:2"):
        with pytest.raises(SystemExit, match=f"--scenarios: got '{bad}', expected"):
            nl.parse_scenarios(bad, default)


def test_in_sample_against_out_of_sample_measures():
    """The consistency block: the in-sample CVaR and probability are the solve's report's; the
    out-of-sample CVaR_0.9 of 10 equal-weight draws is the largest one (the tail mass 0.1 is one
    draw), WOBmax divided by f_c,cr; the bootstrap interval holds it; P(> max) and its binomial
    standard error from the draws."""
    from drillopt.optim.studyfile import load_study

    study = load_study(STUDY)
    nl = _nonlinear_script()
    wob = [80e3, 82e3, 85e3, 90e3, 95e3, 99e3, 101e3, 92e3, 88e3, 110e3]
    entry = {
        "in_sample": {
            "limits": {
                "buckling": {"measure": 0.97, "probability_over_max": 0.05},
                "stick_slip": {"measure": 0.1, "probability_over_max": 0.0},
            }
        },
        "out_of_sample": {
            "wob_max_samples_n": wob,
            "critical_bit_force_n": 100e3,
            "severity_samples": [0.1] * 9 + [0.6],
        },
    }
    out = nl.consistency(entry, study)
    b = out["buckling"]
    assert (b["in_sample_cvar"], b["in_sample_p_over_max"]) == (0.97, 0.05)
    assert b["out_of_sample_cvar"] == pytest.approx(1.10, rel=1e-12)
    lo, hi = b["out_of_sample_cvar_90"]
    assert lo <= hi <= 1.10 + 1e-12 and lo >= 0.8
    assert b["out_of_sample_p_over_max"] == pytest.approx(0.2)
    assert b["out_of_sample_p_standard_error"] == pytest.approx((0.2 * 0.8 / 10) ** 0.5)
    assert b["out_of_sample_draws"] == 10
    s = out["stick_slip"]
    assert s["out_of_sample_cvar"] == pytest.approx(0.6) and s["out_of_sample_p_over_max"] == 0.1
