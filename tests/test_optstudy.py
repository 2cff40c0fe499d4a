"""Tests of the study files of the robust setpoint optimisation (drillopt.optim.studyfile)."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from collections.abc import Callable
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - python 3.10
    import tomli as tomllib

from drillopt.dynamics.system import PARAMETERS, DynamicsOptions
from drillopt.io.casefile import CaseError, case_to_dict, dumps_toml, load_case, save_case
from drillopt.io.schema import SchemaError
from drillopt.optim.study import (
    DECISIONS,
    LIMITS,
    Decision,
    Limit,
    Study,
    StudyError,
    Uncertainty,
)
from drillopt.optim.studyfile import load_study, save_study, study_to_dict
from drillopt.reduced.critical import CriticalBitForce
from drillopt.reduced.model import Model
from drillopt.uq.laws import max_sigma

STUDY_FILE = Path(__file__).resolve().parents[1] / "studies" / "robust_vs_nominal.toml"
RPM = 2.0 * math.pi / 60.0  # rad/s
GALLON = 3.785411784e-3  # m3
W1, W2 = 408e3, 1078e3  # hook-load support of the seed case (N)


@pytest.fixture(scope="module")
def seed_case():
    return load_case("ritto2009")


@pytest.fixture
def shipped() -> dict[str, Any]:
    """The shipped study file, parsed but not validated (a fresh copy per test)."""
    return tomllib.loads(STUDY_FILE.read_text(encoding="utf-8"))


def minimal() -> dict[str, Any]:
    """The smallest valid study: name, case, the three decisions and the uncertainty."""
    return {
        "name": "minimal",
        "case": "ritto2009",
        "decision": {
            "bit_force": {"lower": "40 kN", "upper": "100 kN"},
            "rotary_speed": {"lower": 60, "upper": 200},
            "flow": {"lower": "0.5 m/s", "upper": "3 m/s"},
        },
        "uncertainty": {"sigma": "5 kN"},
    }


def problems_of(data: Any, **kwargs: Any) -> list[str]:
    with pytest.raises(StudyError) as info:
        load_study(data, **kwargs)
    assert isinstance(info.value, ValueError)
    assert info.value.problems, "a StudyError must list its problems"
    return info.value.problems


def find(problems: list[str], path: str) -> str:
    """The problem reported on ``path`` (exactly one)."""
    hits = [p for p in problems if p.startswith(f"{path}: got ")]
    assert len(hits) == 1, f"expected one problem on {path}, got {problems}"
    return hits[0]


# --------------------------------------------------------------------------------------------
# The shipped study
# --------------------------------------------------------------------------------------------


def test_shipped_study_loads_in_si(seed_case) -> None:
    study = load_study(STUDY_FILE)
    assert study.name == "robust_vs_nominal"
    assert study.case == seed_case
    assert study.source == str(STUDY_FILE)
    assert study.toml_text == STUDY_FILE.read_text(encoding="utf-8")

    bf, u, om = study.bit_force, study.inlet_velocity, study.rotary_speed
    assert (bf.lower, bf.upper, bf.start, bf.unit_label) == (40e3, 100e3, 80e3, "N")
    assert bf.given_as == "bit_force"
    assert (u.lower, u.upper, u.start, u.unit_label) == (0.5, 3.0, 1.5, "m/s")
    assert om.start == pytest.approx(4.0 * math.pi, rel=1e-15)  # 120 rpm
    assert om.lower == pytest.approx(2.0 * math.pi, rel=1e-15)  # 60 rpm
    assert om.upper == pytest.approx(20.0 * math.pi / 3.0, rel=1e-15)  # 200 rpm
    assert om.unit_label == "rad/s"

    lower, upper = study.bounds()
    np.testing.assert_allclose(lower, [40e3, 0.5, 2.0 * math.pi], rtol=1e-15)
    np.testing.assert_allclose(upper, [100e3, 3.0, 20.0 * math.pi / 3.0], rtol=1e-15)
    np.testing.assert_allclose(study.start_point(), [80e3, 1.5, 4.0 * math.pi], rtol=1e-15)
    assert [d.name for d in study.decisions] == list(DECISIONS) == list(PARAMETERS[:3])

    assert study.uncertainty == Uncertainty(sigma=5e3)
    assert study.sigma_at(60e3) == 5e3
    assert study.window == (20.0, 30.0)
    sim = study.simulation
    assert (sim.t_end, sim.window_start, sim.dt, sim.start, sim.perturbation) == (
        30.0,
        20.0,
        0.002,
        "steady",
        0.01,
    )
    sc = study.scenarios
    assert (sc.rule, sc.n, sc.seed) == ("gauss", 5, 1)
    assert study.objective.risk_weight == 0.0

    assert [lim.name for lim in study.limits] == list(LIMITS)
    assert study.limit("stick_slip") == Limit("stick_slip", True, "cvar", 0.5, 0.9, None, 0.1)
    assert study.limit("buckling") == Limit("buckling", True, "cvar", 1.0, 0.9, None, 100.0)
    assert study.limit("hole_cleaning") == Limit("hole_cleaning", True, "expectation", 0.04)
    assert study.limit("pump") == Limit("pump", False, "deterministic", 20e6)
    assert [lim.name for lim in study.enabled_limits()] == [
        "stick_slip",
        "buckling",
        "hole_cleaning",
    ]

    sv = study.solver
    assert (sv.ipopt_max_iter, sv.ipopt_tol, sv.scp_max_iter) == (100, 1e-6, 50)
    assert (sv.scp_trust_region, sv.scp_tol) == (0.2, 1e-4)
    v = study.verification
    assert v.grid == (5, 3, 5)
    assert v.grid_points == {"bit_force": 5, "inlet_velocity": 3, "rotary_speed": 5}
    assert v.slice == (21, 21)
    assert (v.out_of_sample, v.out_of_sample_seed) == (200, 2)


def test_shipped_study_is_below_the_seed_critical_bit_force() -> None:
    # f_c,cr of the seed: 103.26 kN at 0.5 m/s down to 102.95 kN at 3 m/s (docs/model.md section 5).
    calls: list[float] = []

    def f_cr(u: float) -> float:
        calls.append(u)
        return 103.26e3 - 0.124e3 * u

    load_study(STUDY_FILE, critical_bit_force=f_cr)
    assert calls == [0.5, 1.75, 3.0]  # the two flow bounds and the midpoint


def test_shipped_study_comments_every_field() -> None:
    for line in STUDY_FILE.read_text(encoding="utf-8").splitlines():
        stripped = line.strip()
        if stripped and not stripped.startswith(("#", "[")) and "=" in stripped:
            key = stripped.split("=")[0].strip()
            if key != "description":
                assert "#" in stripped.split("=", 1)[1], f"field {key!r} has no comment"


def test_methods(shipped) -> None:
    study = load_study(shipped)
    opts = study.dynamics_options()
    assert isinstance(opts, DynamicsOptions)
    assert (opts.dt, opts.t_end, opts.start, opts.steady_perturbation) == (
        0.002,
        30.0,
        "steady",
        0.01,
    )
    assert study.dynamics_options(method="fixed-point").method == "fixed-point"

    law = study.hook_load_law()
    assert (law.w1, law.w2, law.w0, law.sigma) == (W1, W2, W2 - 80e3, 5e3)
    assert study.hook_load_law(50e3).w0 == W2 - 50e3

    bf = study.bit_force
    assert bf.scale(70e3) == pytest.approx(0.5)
    assert bf.unscale(0.25) == pytest.approx(55e3)

    data = study.to_dict()
    json.dumps(data)  # JSON-friendly
    assert data["case"] == case_to_dict(study.case)
    assert list(data["decisions"]) == list(DECISIONS)
    assert data["decisions"]["rotary_speed"]["start"] == pytest.approx(4.0 * math.pi)
    assert data["decisions"]["bit_force"]["unit"] == "N"
    assert data["uncertainty"] == {"sigma": 5e3, "delta": None}
    assert data["limits"]["stick_slip"]["beta"] == 0.9
    assert data["verification"]["grid"] == [5, 3, 5]
    with pytest.raises(KeyError, match="vibration"):
        study.limit("vibration")


# --------------------------------------------------------------------------------------------
# Conversions, equivalent forms and defaults
# --------------------------------------------------------------------------------------------


def test_flow_rate_is_converted_to_the_inlet_velocity(shipped, seed_case) -> None:
    area = seed_case.sections[0].inner_area
    shipped["decision"]["flow"] = {"lower": "100 gpm", "upper": "3 m/s", "start": "200 gpm"}
    study = load_study(shipped)
    u = study.inlet_velocity
    assert u.lower == pytest.approx(100 * GALLON / 60 / area, rel=1e-12)
    assert u.start == pytest.approx(200 * GALLON / 60 / area, rel=1e-12)
    assert u.upper == 3.0
    assert u.given_as == "flow_rate"

    shipped["decision"]["flow"] = {"lower": "0.5 m/s", "upper": "500 gpm"}
    u = load_study(shipped).inlet_velocity
    assert u.upper == pytest.approx(500 * GALLON / 60 / area, rel=1e-12)
    assert u.upper == pytest.approx(4.4506, rel=1e-4)  # 500 gpm in the seed's 95 mm bore


@pytest.mark.parametrize(
    ("value", "expected"),
    [(120, 4.0 * math.pi), (120.0, 4.0 * math.pi), ("120", 4.0 * math.pi)]
    + [("2 rev/s", 4.0 * math.pi), ("12.566370614359172 rad/s", 4.0 * math.pi)],
)
def test_rotary_speed_plain_number_is_rpm(shipped, value, expected) -> None:
    shipped["decision"]["rotary_speed"]["start"] = value
    assert load_study(shipped).rotary_speed.start == pytest.approx(expected, rel=1e-14)


def test_hook_load_decision_equals_the_bit_force_decision(shipped) -> None:
    reference = load_study(shipped)
    del shipped["decision"]["bit_force"]
    # w_0 = w_2 - f_c: 1078 - 100 = 978 kN, 1078 - 40 = 1038 kN, 1078 - 80 = 998 kN.
    shipped["decision"]["hook_load"] = {"lower": "978 kN", "upper": "1038 kN", "start": "998 kN"}
    study = load_study(shipped)
    bf = study.bit_force
    assert (bf.lower, bf.upper, bf.start) == (40e3, 100e3, 80e3)
    assert bf.given_as == "hook_load"
    assert bf == reference.bit_force
    assert study == reference

    # The default start (the case's f_c = 100 kN, clipped) is the same in both forms.
    del shipped["decision"]["hook_load"]["start"]
    hl = load_study(shipped).bit_force
    shipped["decision"]["bit_force"] = {"lower": "40 kN", "upper": "100 kN"}
    del shipped["decision"]["hook_load"]
    assert hl == load_study(shipped).bit_force


def test_minimal_study_takes_the_defaults(seed_case) -> None:
    study = load_study(minimal())
    assert study.description == ""
    # Starts: the case's operating point (100 kN, 100 rpm, 1.5 m/s), inside the bounds.
    np.testing.assert_allclose(study.start_point(), [100e3, 1.5, 100 * RPM], rtol=1e-15)
    sim = study.simulation
    assert (sim.t_end, sim.window_start, sim.start, sim.perturbation) == (
        20.0,
        10.0,
        "steady",
        0.01,
    )
    assert sim.dt == DynamicsOptions().dt
    assert (study.scenarios.rule, study.scenarios.n, study.scenarios.seed) == ("gauss", 5, 1)
    assert study.objective.risk_weight == 0.0
    assert study.limits == (
        Limit("stick_slip", True, "cvar", 0.5, beta=0.9, smoothing=0.1),
        Limit("buckling", True, "cvar", 1.0, beta=0.9, smoothing=100.0),
        Limit("hole_cleaning", True, "expectation", 0.04),
        Limit("pump", False, "deterministic", 20e6),
        Limit("top_drive_torque", False, "cvar", 1.0, beta=0.9, smoothing=5.0),
        Limit("top_drive_power", False, "cvar", 1.0, beta=0.9, smoothing=50.0),
        Limit("mse", False, "expectation", 300e6),
        Limit("contact_force", False, "cvar", 100e3, beta=0.9, smoothing=100.0),
        Limit("von_mises", False, "cvar", 517e6, beta=0.9, smoothing=1e5, scf=1.0),
        Limit("fatigue", False, "cvar", 1e-4 / 3600, beta=0.9, scf=1.0),
    )
    s = study.solver
    assert (s.ipopt_max_iter, s.ipopt_tol, s.scp_max_iter, s.scp_trust_region, s.scp_tol) == (
        100,
        1e-6,
        50,
        0.2,
        1e-4,
    )
    v = study.verification
    assert (v.grid, v.slice, v.out_of_sample, v.out_of_sample_seed) == ((5, 3, 5), (21, 21), 200, 2)
    # The shipped study writes the defaults out, so it differs only in name, text and start.
    assert study.limits == load_study(STUDY_FILE).limits


def test_start_defaults_are_clipped_into_the_bounds() -> None:
    data = minimal()
    data["decision"]["bit_force"] = {"lower": "40 kN", "upper": "90 kN"}
    data["decision"]["rotary_speed"] = {"lower": "120 rpm", "upper": "200 rpm"}
    data["decision"]["flow"] = {"lower": "2 m/s", "upper": "3 m/s"}
    study = load_study(data)
    np.testing.assert_allclose(study.start_point(), [90e3, 2.0, 120 * RPM], rtol=1e-15)


def test_partial_tables_and_other_forms() -> None:
    data = minimal()
    data["uncertainty"] = {"delta": 0.005}
    data["limits"] = {
        "stick_slip": {"form": "chance", "max": 0.6},
        "hole_cleaning": {"form": "cvar"},
        "pump": {"enabled": True},
    }
    data["simulation"] = {"start": "seed", "t_end": "30 s"}
    data["scenarios"] = {"rule": "sample", "n": 64, "seed": 7}
    study = load_study(data)
    assert study.limit("stick_slip") == Limit("stick_slip", True, "chance", 0.6, None, 0.1, 0.1)
    assert study.limit("hole_cleaning") == Limit("hole_cleaning", True, "cvar", 0.04, beta=0.9)
    assert study.limit("buckling") == Limit("buckling", True, "cvar", 1.0, 0.9, None, 100.0)
    assert study.limit("pump").enabled
    assert (study.simulation.start, study.simulation.t_end) == ("seed", 30.0)
    assert study.dynamics_options().start == "seed"
    assert study.uncertainty == Uncertainty(delta=0.005)
    assert study.sigma_at(80e3) == pytest.approx(0.005 * (W2 - 80e3))
    assert study.hook_load_law(80e3).sigma == pytest.approx(0.005 * 998e3)


def test_relative_case_path_is_relative_to_the_study_file(tmp_path, monkeypatch, seed_case):
    other = seed_case.replace(
        name="heavy_mud", fluid=dataclasses.replace(seed_case.fluid, density=1500.0)
    )
    (tmp_path / "cases").mkdir()
    save_case(other, tmp_path / "cases" / "heavy.toml")
    data = minimal()
    data["case"] = "cases/heavy.toml"
    # the heavier mud lowers f_c,cr below 100 kN (99.99 kN at 3 m/s): a lower upper bound
    data["decision"]["bit_force"]["upper"] = "90 kN"
    study_path = tmp_path / "study.toml"
    study_path.write_text(dumps_toml(data), encoding="utf-8")
    monkeypatch.chdir(tmp_path / "cases")  # not the study's directory
    study = load_study(study_path)
    assert study.case == other
    assert study.case.fluid.density == 1500.0


# --------------------------------------------------------------------------------------------
# Round trip
# --------------------------------------------------------------------------------------------


def test_save_load_round_trip_of_the_shipped_study(tmp_path) -> None:
    study = load_study(STUDY_FILE)
    path = save_study(study, tmp_path / "again.toml")
    again = load_study(path)
    assert again == study
    assert again.source == str(path) != study.source
    assert 'case = "ritto2009"' in path.read_text(encoding="utf-8")  # built-in: by name
    assert study_to_dict(again) == study_to_dict(study)


def test_save_load_round_trip_of_other_forms(tmp_path, seed_case) -> None:
    data = minimal()
    other = seed_case.replace(gravity=9.80665, name="ritto2009")  # not the built-in one
    data["case"] = case_to_dict(other)
    data["description"] = 'hook load, "delta", chance'
    del data["decision"]["bit_force"]
    data["decision"]["hook_load"] = {"lower": "990.1 kN", "upper": "1030.7 kN", "start": "1 MN"}
    data["decision"]["flow"] = {"lower": "100 gpm", "upper": "400 gpm", "start": "1.1 m/s"}
    data["decision"]["rotary_speed"] = {"lower": 55.5, "upper": "3 rev/s", "start": "101 rpm"}
    data["uncertainty"] = {"delta": 0.0031}
    data["simulation"] = {"start": "seed", "dt": "1.3 ms", "window_start": "7.7 s"}
    data["scenarios"] = {"rule": "sample", "n": 33, "seed": 5}
    data["objective"] = {"risk_weight": 0.37}
    data["limits"] = {
        "stick_slip": {"form": "chance", "eps": 0.05, "smoothing": "0.3 rpm"},
        "buckling": {"form": "chance", "max": 0.9, "eps": 0.01, "smoothing": "0.2 klbf"},
        "hole_cleaning": {"enabled": False, "form": "cvar", "beta": 0.95},
        "pump": {"enabled": True, "max": "3000 psi"},
    }
    data["solver"] = {"ipopt_tol": 3.3e-7, "scp_trust_region": 1.0}
    data["verification"] = {"grid": [3, 2, 4], "slice": [11, 7], "out_of_sample": 50}
    study = load_study(data)
    assert study.case == other
    path = save_study(study, tmp_path / "other.toml")
    text = path.read_text(encoding="utf-8")
    assert "[case]" in text  # not a built-in case: written inline
    again = load_study(path)
    assert again == study
    assert again.limit("pump").max == pytest.approx(3000 * 6894.757293168361)
    assert again.limit("buckling").smoothing == pytest.approx(200 * 4.4482216152605)


# --------------------------------------------------------------------------------------------
# Invalid studies: every problem names the field, the value and what was expected
# --------------------------------------------------------------------------------------------


def _set(path: str, value: Any) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        *heads, last = path.split(".")
        table = data
        for key in heads:
            table = table.setdefault(key, {})
        table[last] = value

    return edit


def _delete(path: str) -> Callable[[dict[str, Any]], None]:
    def edit(data: dict[str, Any]) -> None:
        *heads, last = path.split(".")
        table = data
        for key in heads:
            table = table[key]
        del table[last]

    return edit


def _hook_load_instead(data: dict[str, Any]) -> None:
    del data["decision"]["bit_force"]
    data["decision"]["hook_load"] = {"lower": "400 kN", "upper": "1038 kN"}


SMAX_40KN = max_sigma(W1, W2, W2 - 40e3)  # binding end of the shipped range [40, 100] kN

BAD = [
    # (edit, field, value shown, words of what was expected)
    (_set("decision.bit_force.lower", "-5 kN"), "decision.bit_force.lower", "'-5 kN'", ["> 0 N"]),
    (
        _set("decision.bit_force.upper", "700 kN"),
        "decision.bit_force.upper",
        "'700 kN'",
        ["670 kN"],
    ),
    (
        _set("decision.rotary_speed.upper", "20 m"),
        "decision.rotary_speed.upper",
        "'20 m'",
        ["rad/s"],
    ),
    (_set("decision.rotary_speed.lower", -10), "decision.rotary_speed.lower", "-10", ["> 0"]),
    (_set("decision.flow.lower", "500 gpx"), "decision.flow.lower", "'500 gpx'", ["'gpm'", "m/s"]),
    (_set("decision.flow.lower", "-1 m/s"), "decision.flow.lower", "'-1 m/s'", [">= 0"]),
    (_set("decision.flow.upper", 3), "decision.flow.upper", "3", ["m^3/s", "m/s"]),
    (_set("simulation.t_end", 20), "simulation.t_end", "20", ["unit is required"]),
    (_set("simulation.t_stop", "5 s"), "simulation.t_stop", "an unknown field", ["t_end"]),
    (_set("limits.vibration", {"max": 1}), "limits.vibration", "an unknown table", ["pump"]),
    (_set("solvr", {"x": 1}), "solvr", "an unknown table [solvr]", ["'solver'"]),
    (_set("decision.bit_force.first", "1 kN"), "decision.bit_force.first", "an unknown", ["start"]),
    (_delete("decision.rotary_speed"), "decision.rotary_speed", "nothing", ["lower", "upper"]),
    (_delete("decision.bit_force"), "decision.bit_force", "nothing", ["[decision.hook_load]"]),
    (_delete("decision.flow.upper"), "decision.flow.upper", "nothing", ["upper bound"]),
    (_delete("decision"), "decision", "nothing (missing table)", ["[decision.flow]"]),
    (_delete("uncertainty"), "uncertainty", "nothing (missing table)", ["sigma", "delta"]),
    (_delete("name"), "name", "nothing (missing field)", ["a string"]),
    (_delete("case"), "case", "nothing (missing field)", ["ritto2009"]),
    (_set("case", "ritto"), "case", "'ritto'", ["did you mean 'ritto2009'"]),
    (
        _set("decision.hook_load", {"lower": "978 kN", "upper": "1038 kN"}),
        "decision.hook_load",
        "both [decision.bit_force] and [decision.hook_load]",
        ["exactly one"],
    ),
    (_hook_load_instead, "decision.hook_load.lower", "'400 kN'", ["]408 kN, 1078 kN["]),
    (_set("decision.bit_force.lower", "100 kN"), "decision.bit_force.lower", "'100 kN'", ["<"]),
    (
        _set("decision.rotary_speed.start", "250 rpm"),
        "decision.rotary_speed.start",
        "'250 rpm'",
        ["[60 rpm, 200 rpm]"],
    ),
    (_set("decision.flow.start", "0.1 m/s"), "decision.flow.start", "'0.1 m/s'", ["[0.5 m/s"]),
    (_set("limits.stick_slip.form", "worst"), "limits.stick_slip.form", "'worst'", ["'cvar'"]),
    (
        _set("limits.buckling.form", "expectation"),
        "limits.buckling.form",
        "'expectation'",
        ["'chance'"],
    ),
    (_set("limits.stick_slip.beta", 1.5), "limits.stick_slip.beta", "1.5", ["]0, 1["]),
    (_set("limits.buckling.beta", 0.0), "limits.buckling.beta", "0.0", ["]0, 1["]),
    (
        _set("limits.hole_cleaning.beta", 0.9),
        "limits.hole_cleaning.beta",
        "0.9",
        ["only used by form = 'cvar'"],
    ),
    (_set("limits.stick_slip.eps", 0.1), "limits.stick_slip.eps", "0.1", ["form = 'chance'"]),
    (_set("limits.hole_cleaning.max", 1.5), "limits.hole_cleaning.max", "1.5", ["]0, 1["]),
    (_set("limits.stick_slip.max", 0), "limits.stick_slip.max", "0", ["> 0"]),
    (_set("limits.pump.max", "20 m"), "limits.pump.max", "'20 m'", ["Pa"]),
    (_set("limits.pump.enabled", "yes"), "limits.pump.enabled", "'yes'", ["true or false"]),
    (_set("limits.buckling.smoothing", "-1 N"), "limits.buckling.smoothing", "'-1 N'", ["> 0 N"]),
    (
        _set("simulation.window_start", "30 s"),
        "simulation.window_start",
        "'30 s'",
        ["< simulation.t_end"],
    ),
    (_set("simulation.window_start", "-1 s"), "simulation.window_start", "'-1 s'", [">= 0 s"]),
    (_set("simulation.dt", "10 s"), "simulation.dt", "'10 s'", ["< t_end - window_start = 10 s"]),
    (_set("simulation.start", "cold"), "simulation.start", "'cold'", ["'steady'", "'seed'"]),
    (
        lambda d: d["simulation"].update(start="seed"),
        "simulation.perturbation",
        "0.01",
        ["only used by start = 'steady'"],
    ),
    (_set("scenarios.rule", "mc"), "scenarios.rule", "'mc'", ["'gauss'", "'sample'"]),
    (_set("scenarios.n", 0), "scenarios.n", "0", [">= 1"]),
    (_set("scenarios.n", 2.5), "scenarios.n", "2.5", ["an integer"]),
    (_set("scenarios.seed", -1), "scenarios.seed", "-1", [">= 0"]),
    (_set("objective.risk_weight", -0.1), "objective.risk_weight", "-0.1", [">= 0"]),
    (_set("solver.ipopt_max_iter", 0), "solver.ipopt_max_iter", "0", [">= 1"]),
    (_set("solver.scp_trust_region", 1.5), "solver.scp_trust_region", "1.5", ["]0, 1]"]),
    (_set("solver.scp_tol", "1e-4"), "solver.scp_tol", "'1e-4'", ["a plain number"]),
    (_set("uncertainty.sigma", "70 kN"), "uncertainty.sigma", "'70 kN'", [f"{SMAX_40KN:.8g} N"]),
    (_set("uncertainty.sigma", "5 m"), "uncertainty.sigma", "'5 m'", ["units of N"]),
    (_set("uncertainty.sigma", "0 kN"), "uncertainty.sigma", "'0 kN'", ["> 0 N"]),
    (
        _set("uncertainty.delta", 0.005),
        "uncertainty.delta",
        "both sigma = '5 kN' and delta = 0.005",
        ["exactly one"],
    ),
    (
        lambda d: d.update(uncertainty={"delta": 0.05}),
        "uncertainty.delta",
        "0.05",
        [f"{SMAX_40KN / (W2 - 40e3):.8g}"],
    ),
    (
        _set("verification.out_of_sample_seed", 1),
        "verification.out_of_sample_seed",
        "1",
        ["different from scenarios.seed = 1"],
    ),
    (_set("verification.grid", [5, 1, 3]), "verification.grid[1]", "1", [">= 2"]),
    (_set("verification.grid", [5, 5]), "verification.grid", "[5, 5]", ["3 integers"]),
    (_set("verification.slice", [21, "21"]), "verification.slice[1]", "'21'", ["an integer"]),
    (_set("verification.out_of_sample", 0), "verification.out_of_sample", "0", [">= 1"]),
]


@pytest.mark.parametrize(("edit", "path", "got", "words"), BAD, ids=[b[1] for b in BAD])
def test_bad_value_is_reported(shipped, edit, path, got, words) -> None:
    edit(shipped)
    problems = problems_of(shipped)
    problem = find(problems, path)
    assert problem.startswith(f"{path}: got {got}"), problem
    assert ", expected " in problem
    for word in words:
        assert word in problem, f"{word!r} not in {problem!r}"


def test_sigma_message_states_the_largest_admissible_sigma(shipped) -> None:
    shipped["uncertainty"]["sigma"] = "30 kN"
    problem = find(problems_of(shipped), "uncertainty.sigma")
    # Largest admissible sigma over [40, 100] kN: at f_c = 40 kN (w_0 = 1038 kN), 27.03 kN.
    assert SMAX_40KN == pytest.approx(27026.557, rel=1e-7)
    assert SMAX_40KN < max_sigma(W1, W2, W2 - 100e3)
    assert "27.026557 kN" in problem and "f_c = 40 kN" in problem
    shipped["uncertainty"]["sigma"] = "27 kN"  # just below: admissible
    assert load_study(shipped).uncertainty.sigma == 27e3


def test_upper_bit_force_above_the_critical_bit_force(shipped) -> None:
    def f_cr(u: float) -> float:
        return 96e3 - 1e3 * u  # 95.5 kN at 0.5 m/s, 93 kN at 3 m/s

    problem = find(problems_of(shipped, critical_bit_force=f_cr), "decision.bit_force.upper")
    assert problem.startswith(
        "decision.bit_force.upper: got '100 kN', expected a bit force < 93 kN"
    )
    assert "U_i = 3 m/s" in problem and "not valid" in problem
    # The same through a hook-load decision: its lower bound gives the largest bit force.
    _hook_load_instead(shipped)
    shipped["decision"]["hook_load"]["lower"] = "978 kN"
    problem = find(problems_of(shipped, critical_bit_force=f_cr), "decision.hook_load.lower")
    assert "'978 kN'" in problem and "985 kN" in problem  # w_2 - 93 kN
    # A critical bit force above the bound is accepted.
    assert load_study(shipped, critical_bit_force=lambda u: 103e3).bit_force.upper == 100e3


def test_load_checks_against_the_model_and_keeps_it(shipped) -> None:
    study = load_study(shipped)
    assert isinstance(study.model, Model) and study.model.case == study.case
    crit = study.critical_bit_force
    assert isinstance(crit, CriticalBitForce)
    # the seed's f_c,cr (docs/model.md section 5): 103.26 kN at 0.5 m/s, 102.95 kN at 3 m/s
    assert crit(0.5) == pytest.approx(103.256e3, rel=1e-5)
    assert crit(3.0) == pytest.approx(102.951e3, rel=1e-5)
    assert load_study(shipped).model is study.model  # one model for the studies of a case
    assert "model" not in study_to_dict(study) and "model" not in study.to_dict()
    assert "critical_bit_force" not in repr(study)
    # without any argument, the bound is checked against the model's f_c,cr
    shipped["decision"]["bit_force"]["upper"] = "103 kN"
    problem = find(problems_of(shipped), "decision.bit_force.upper")
    assert "expected a bit force < 102.95149 kN (got 103 kN)" in problem
    assert "U_i = 3 m/s" in problem
    # a given critical bit force replaces the model's, and is kept
    own = lambda u: 104e3  # noqa: E731
    assert load_study(shipped, critical_bit_force=own).critical_bit_force is own


def test_errors_are_schema_errors(shipped) -> None:
    shipped["scenarios"]["n"] = 0
    with pytest.raises(SchemaError) as info:
        load_study(shipped)
    assert isinstance(info.value, StudyError) and issubclass(CaseError, SchemaError)


def test_inline_case_problems_are_reported_under_case(shipped, seed_case) -> None:
    case = case_to_dict(seed_case)
    case["fluid"]["density"] = "-3 kg/m^3"
    shipped["case"] = case
    problem = find(problems_of(shipped), "case.fluid.density")
    assert "'-3 kg/m^3'" in problem


def test_case_file_problems_are_reported_under_case(shipped, tmp_path) -> None:
    text = files("drillopt").joinpath("cases", "ritto2009.toml").read_text(encoding="utf-8")
    (tmp_path / "bad.toml").write_text(text.replace('"0.3 m"', '"0.3 kg"'), encoding="utf-8")
    shipped["case"] = "bad.toml"
    path = tmp_path / "study.toml"
    path.write_text(dumps_toml(shipped), encoding="utf-8")
    with pytest.raises(StudyError) as info:
        load_study(path)
    assert info.value.source == str(path)
    problem = find(info.value.problems, "case.borehole.diameter")
    assert "'0.3 kg'" in problem and "bad.toml" in problem


def test_many_problems_are_all_reported(shipped) -> None:
    shipped["decision"]["bit_force"]["lower"] = "-5 kN"
    shipped["decision"]["rotary_speed"]["upper"] = "20 m"
    shipped["decision"]["flow"]["start"] = "5 m/s"
    shipped["simulation"]["window_start"] = "30 s"
    shipped["limits"]["stick_slip"]["form"] = "worst"
    shipped["limits"]["hole_cleaning"]["beta"] = 0.9
    shipped["verification"]["grid"] = [5, 1, 3]
    shipped["verification"]["out_of_sample_seed"] = 1
    shipped["colour"] = "blue"
    with pytest.raises(StudyError) as info:
        load_study(shipped)
    paths = [
        "decision.bit_force.lower",
        "decision.rotary_speed.upper",
        "decision.flow.start",
        "simulation.window_start",
        "limits.stick_slip.form",
        "limits.hole_cleaning.beta",
        "verification.grid[1]",
        "verification.out_of_sample_seed",
        "colour",
    ]
    for path in paths:
        find(info.value.problems, path)
    assert len(info.value.problems) == len(paths)
    assert f"invalid study <dict> ({len(paths)} problems):" in str(info.value)


def test_both_force_tables_still_report_their_values(shipped) -> None:
    shipped["decision"]["bit_force"]["lower"] = "-5 kN"
    shipped["decision"]["hook_load"] = {"lower": "1 m", "upper": "1038 kN"}
    problems = problems_of(shipped)
    find(problems, "decision.hook_load")
    find(problems, "decision.bit_force.lower")
    find(problems, "decision.hook_load.lower")


def test_file_errors(tmp_path) -> None:
    with pytest.raises(StudyError, match="existing study file") as info:
        load_study(tmp_path / "missing.toml")
    assert info.value.problems[0].startswith("study: got ")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n", encoding="utf-8")
    with pytest.raises(StudyError, match="invalid TOML") as info:
        load_study(bad)
    assert info.value.source == str(bad)
    with pytest.raises(StudyError, match="expected a path"):
        load_study(42)  # type: ignore[arg-type]


def test_study_is_frozen_and_hashable() -> None:
    study = load_study(STUDY_FILE)
    with pytest.raises(AttributeError):
        study.name = "other"  # type: ignore[misc]
    assert hash(study) == hash(load_study(copy.deepcopy(tomllib.loads(study.toml_text))))
    assert isinstance(study, Study) and isinstance(study.bit_force, Decision)
