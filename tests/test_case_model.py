"""The case file's ``[model]`` table (ModelOptions): parsing, defaults, errors, round trip."""

from __future__ import annotations

import dataclasses
from importlib.resources import files
from typing import Any

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - python 3.10
    import tomli as tomllib

from drillopt.io.case import ModelOptions
from drillopt.io.casefile import CaseError, case_to_dict, dumps_toml, load_case, save_case


@pytest.fixture
def seed() -> dict[str, Any]:
    """The built-in case file, parsed but not validated (a fresh copy per test)."""
    text = files("drillopt").joinpath("cases", "ritto2009.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def _problems(data: dict[str, Any]) -> list[str]:
    with pytest.raises(CaseError) as info:
        load_case(data)
    return info.value.problems


# --------------------------------------------------------------------------------------------
# Parsing and defaults
# --------------------------------------------------------------------------------------------


def test_defaults_when_absent(seed) -> None:
    assert "model" not in seed  # the built-in case leaves the forces at their defaults
    case = load_case(seed)
    assert case.model == ModelOptions()
    assert case.model.nonlinear_forces is False
    assert case.model.kinematics == "consistent"
    assert load_case("ritto2009").model == ModelOptions()


def test_empty_table_gives_the_defaults(seed) -> None:
    seed["model"] = {}
    assert load_case(seed).model == ModelOptions()


@pytest.mark.parametrize("on", [True, False])
def test_nonlinear_forces_true_and_false(seed, on: bool) -> None:
    seed["model"] = {"nonlinear_forces": on}
    model = load_case(seed).model
    assert model.nonlinear_forces is on
    assert model.kinematics == "consistent"


@pytest.mark.parametrize("kinematics", ["seed", "consistent"])
def test_kinematics(seed, kinematics: str) -> None:
    seed["model"] = {"kinematics": kinematics}
    assert load_case(seed).model == ModelOptions(nonlinear_forces=False, kinematics=kinematics)


def test_both_fields_from_toml_text(seed) -> None:
    text = dumps_toml(seed) + '\n[model]\nnonlinear_forces = true\nkinematics = "seed"\n'
    case = load_case(tomllib.loads(text))
    assert case.model == ModelOptions(nonlinear_forces=True, kinematics="seed")
    # the rest of the case is untouched
    assert case.replace(model=ModelOptions()) == load_case("ritto2009")


# --------------------------------------------------------------------------------------------
# Errors: the field, the value and what was expected
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "expected"),
    [
        (
            {"nonlinear_forces": "yes"},
            "model.nonlinear_forces: got 'yes', expected true or false (no quotes)",
        ),
        (
            {"nonlinear_forces": "true"},
            "model.nonlinear_forces: got 'true', expected true or false (no quotes)",
        ),
        (
            {"nonlinear_forces": 1},
            "model.nonlinear_forces: got 1, expected true or false (no quotes)",
        ),
        (
            {"nonlinear_forces": 0.0},
            "model.nonlinear_forces: got 0.0, expected true or false (no quotes)",
        ),
        (
            {"kinematics": "exact"},
            "model.kinematics: got 'exact', expected one of 'consistent' or 'seed'",
        ),
        (
            {"kinematics": "Seed"},
            "model.kinematics: got 'Seed', expected one of 'consistent' or 'seed'; "
            "did you mean 'seed'?",
        ),
        (
            {"kinematics": True},
            "model.kinematics: got True, expected a string, one of 'consistent' or 'seed'",
        ),
    ],
)
def test_bad_value_names_field_value_and_expected(seed, table, expected: str) -> None:
    seed["model"] = table
    assert _problems(seed) == [expected]


def test_unknown_key_is_named_with_a_hint(seed) -> None:
    seed["model"] = {"nonlinear": True}
    (problem,) = _problems(seed)
    assert problem.startswith("model.nonlinear: got an unknown field 'nonlinear' = True, expected")
    assert "one of nonlinear_forces, kinematics" in problem
    assert "did you mean 'nonlinear_forces'?" in problem


def test_unknown_key_without_a_close_match(seed) -> None:
    seed["model"] = {"solver": "newton", "nonlinear_forces": True}
    (problem,) = _problems(seed)
    assert problem == (
        "model.solver: got an unknown field 'solver' = 'newton', expected one of "
        "nonlinear_forces, kinematics"
    )


def test_model_must_be_a_table(seed) -> None:
    seed["model"] = True
    assert _problems(seed) == ["model: got True, expected a table ([model])"]


def test_every_problem_of_the_table_is_reported(seed) -> None:
    seed["model"] = {"nonlinear_forces": "yes", "kinematics": "exact", "extra": 1}
    problems = _problems(seed)
    assert len(problems) == 3
    text = "\n".join(problems)
    for part in ("model.nonlinear_forces: got 'yes'", "model.kinematics: got 'exact'"):
        assert part in text
    assert "model.extra: got an unknown field 'extra' = 1" in text


def test_error_from_a_file_names_the_file(seed, tmp_path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(dumps_toml(seed) + '\n[model]\nnonlinear_forces = "yes"\n', encoding="utf-8")
    with pytest.raises(CaseError) as info:
        load_case(path)
    message = str(info.value)
    assert str(path) in message
    assert "model.nonlinear_forces: got 'yes', expected true or false (no quotes)" in message


# --------------------------------------------------------------------------------------------
# Round trip through the case writer
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "model",
    [
        ModelOptions(nonlinear_forces=True),
        ModelOptions(nonlinear_forces=True, kinematics="seed"),
        ModelOptions(nonlinear_forces=False, kinematics="seed"),
    ],
)
def test_round_trip_keeps_the_model_options(tmp_path, model: ModelOptions) -> None:
    case = load_case().replace(model=model)
    data = case_to_dict(case)
    assert data["model"] == dataclasses.asdict(model)
    assert load_case(data) == case
    path = save_case(case, tmp_path / "case.toml")
    text = path.read_text(encoding="utf-8")
    assert "[model]" in text
    assert f"nonlinear_forces = {'true' if model.nonlinear_forces else 'false'}" in text
    again = load_case(path)
    assert again == case and again.model == model
    # writing the reloaded case gives the same file
    assert save_case(again, tmp_path / "again.toml").read_text() == text


def test_default_model_is_not_written(tmp_path) -> None:
    case = load_case()
    assert "model" not in case_to_dict(case)
    text = save_case(case, tmp_path / "case.toml").read_text(encoding="utf-8")
    assert "[model]" not in text
    assert load_case(tmp_path / "case.toml").model == ModelOptions()


def test_refined_case_keeps_the_model_options() -> None:
    case = load_case().replace(model=ModelOptions(nonlinear_forces=True, kinematics="seed"))
    assert case.refined(2).model == case.model


def test_model_options_validate_themselves():
    """ModelOptions built in code refuse bad values (not only on reload)."""
    from drillopt.io.case import ModelOptions

    with pytest.raises(ValueError, match=r"model.kinematics: got 'exact'"):
        ModelOptions(kinematics="exact")
    with pytest.raises(ValueError, match=r"model.nonlinear_forces: got 1, expected true or false"):
        ModelOptions(nonlinear_forces=1)
