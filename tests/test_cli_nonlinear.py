"""``--nonlinear`` / ``--kinematics`` of ``drillopt simulate`` and ``drillopt montecarlo``, and the
case's ``[model]`` table through the command line (short runs, in-process)."""

from __future__ import annotations

import contextlib
import io
import json
import math
from importlib.resources import files

import numpy as np
import pytest
import zarr

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - python 3.10
    import tomli as tomllib

from drillopt.cli import main
from drillopt.dynamics.results import Result
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.case import ModelOptions
from drillopt.io.casefile import dumps_toml, load_case
from drillopt.uq.montecarlo import MonteCarloResult, MonteCarloStudy, run_montecarlo

#: 50 steps of 2 ms on the CasADi virtual machine (a nonlinear build takes about 2 s)
VM = ["--t-end", "0.1", "--quiet", "--no-compile"]
#: metrics of the report that must be finite numbers
FINITE = (
    "mean_rop_m_per_s",
    "stick_slip_severity",
    "stick_time_fraction",
    "mean_wob_n",
    "max_wob_n",
    "min_bit_speed_rad_per_s",
    "max_bit_speed_rad_per_s",
    "max_top_drive_torque_n_m",
)
#: a two-realisation Monte Carlo study in one batch, serial, on the virtual machine
MC = [
    "montecarlo",
    "--samples",
    "2",
    "--sigma",
    "5 kN",
    "--seed",
    "4",
    "--batch",
    "2",
    "--executor",
    "serial",
    "--json",
    *VM,
]


#: a private code-generation cache for this module (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("private_codegen_cache")


def _case_file(tmp_path, name: str, model: dict) -> str:
    """The built-in case with a [model] table, written to a TOML file."""
    text = files("drillopt").joinpath("cases", "ritto2009.toml").read_text(encoding="utf-8")
    data = tomllib.loads(text)
    data["model"] = model
    path = tmp_path / f"{name}.toml"
    path.write_text(dumps_toml(data), encoding="utf-8")
    return str(path)


def _simulate_json(capsys, argv) -> dict:
    code = main(["simulate", *argv, "--json"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    return json.loads(cap.out)  # stdout holds the JSON object only


def _assert_finite(report: dict) -> None:
    for key in FINITE:
        value = report[key]
        assert isinstance(value, (int, float)) and math.isfinite(value), (key, value)
    assert report["unconverged_steps"] == 0
    assert report["steps"] == 50


# ------------------------------------------------------------------------------------------------
# simulate
# ------------------------------------------------------------------------------------------------


def _run_quiet(argv) -> dict:
    """The JSON report of a command (for module fixtures, which have no capsys)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    assert code == 0, err.getvalue()
    return json.loads(out.getvalue())


@pytest.fixture(scope="module")
def linear_report():
    """The run without the flag (the case's default: off), on the virtual machine."""
    return _run_quiet(["simulate", "ritto2009", *VM, "--json"])


def test_simulate_without_the_flag_reports_off(linear_report):
    assert linear_report["nonlinear_forces"] is False
    assert linear_report["kinematics"] == "consistent"  # the case's, recorded even when off
    _assert_finite(linear_report)


def test_simulate_nonlinear_compiled(tmp_path, capsys, linear_report):
    """The command of the brief, compiled to C (once): on, finite metrics, in the file too."""
    nc = tmp_path / "nonlinear.nc"
    out = _simulate_json(
        capsys, ["ritto2009", "--nonlinear", "--t-end", "0.1", "--quiet", "--out", str(nc)]
    )
    assert out["nonlinear_forces"] is True
    assert out["kinematics"] == "consistent"
    _assert_finite(out)
    # the forces reach the dynamics: the run is not the linear one (same setpoint and steps)
    assert out["bit_force_n"] == linear_report["bit_force_n"]
    assert out["mean_rop_m_per_s"] != linear_report["mean_rop_m_per_s"]
    # the NetCDF file keeps the resolved options (its attributes are JSON: booleans survive)
    opts = Result.load(nc).attrs["options"]
    assert opts["nonlinear"] is True and opts["kinematics"] == "consistent"


@pytest.fixture(scope="module")
def seed_kinematics_report():
    """The run with --nonlinear --kinematics seed on the built-in case, on the virtual machine
    (one build and run for the tests that read it)."""
    return _run_quiet(
        ["simulate", "ritto2009", "--nonlinear", "--kinematics", "seed", *VM, "--json"]
    )


def test_simulate_nonlinear_vm_with_seed_kinematics(seed_kinematics_report):
    out = seed_kinematics_report
    assert out["nonlinear_forces"] is True
    assert out["kinematics"] == "seed"
    assert out["backend"] == "vm"
    _assert_finite(out)


def test_case_file_turns_the_forces_on(tmp_path, capsys, seed_kinematics_report):
    path = _case_file(tmp_path, "on", {"nonlinear_forces": True, "kinematics": "seed"})
    out = _simulate_json(capsys, [path, *VM])
    assert out["nonlinear_forces"] is True
    assert out["kinematics"] == "seed"
    _assert_finite(out)
    # the same run as the flags on the built-in case
    flags = seed_kinematics_report
    for key in (*FINITE, "max_iterations", "hook_load_n"):
        assert out[key] == flags[key], key


def test_flags_override_the_case_file(tmp_path, capsys, linear_report):
    path = _case_file(tmp_path, "on", {"nonlinear_forces": True, "kinematics": "seed"})
    off = _simulate_json(capsys, [path, "--no-nonlinear", *VM])
    assert off["nonlinear_forces"] is False
    for key in FINITE:
        assert off[key] == linear_report[key], key
    other = _simulate_json(capsys, [path, "--kinematics", "consistent", *VM])
    assert other["nonlinear_forces"] is True and other["kinematics"] == "consistent"


def test_case_file_off_and_text_report(tmp_path, capsys):
    path = _case_file(tmp_path, "off", {"nonlinear_forces": False})
    assert main(["simulate", path, *VM]) == 0
    text = capsys.readouterr().out
    assert "nonlinear forces f_ke, f_se off" in text
    assert main(["simulate", path, "--nonlinear", *VM]) == 0
    text = capsys.readouterr().out
    assert "nonlinear forces f_ke, f_se on (consistent kinematics)" in text


@pytest.mark.parametrize("command", ["simulate", "montecarlo"])
def test_bad_kinematics_is_rejected_by_argparse(capsys, command):
    argv = [command, "--kinematics", "exact", "--quiet"]
    if command == "montecarlo":
        argv += ["--samples", "2", "--sigma", "5 kN"]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert "--kinematics" in cap.err and "invalid choice: 'exact'" in cap.err
    assert "'consistent'" in cap.err and "'seed'" in cap.err


@pytest.mark.parametrize("command", ["simulate", "montecarlo"])
def test_nonlinear_takes_no_value(capsys, command):
    with pytest.raises(SystemExit) as exc:
        main([command, "--nonlinear=yes"])
    assert exc.value.code == 2
    assert "--nonlinear" in capsys.readouterr().err


def test_bad_case_file_model_value_is_a_clean_error(tmp_path, capsys):
    path = _case_file(tmp_path, "bad", {"nonlinear_forces": "yes"})
    assert main(["simulate", path, *VM]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert "model.nonlinear_forces: got 'yes', expected true or false" in cap.err


# ------------------------------------------------------------------------------------------------
# montecarlo
# ------------------------------------------------------------------------------------------------


def _store_arrays(path) -> dict[str, np.ndarray]:
    group = zarr.open_group(store=str(path), mode="r")
    return {name: np.asarray(group[name][:]) for name in sorted(group.array_keys())}


@pytest.fixture(scope="module")
def nonlinear_store(tmp_path_factory):
    """Two realisations with --nonlinear --kinematics seed, in a store; and the JSON report."""
    path = tmp_path_factory.mktemp("mc") / "nonlinear.zarr"
    report = _run_quiet([*MC, "--nonlinear", "--kinematics", "seed", "--store", str(path)])
    return path, report


def test_montecarlo_records_the_nonlinear_forces(nonlinear_store):
    path, report = nonlinear_store
    assert report["nonlinear_forces"] is True
    assert report["kinematics"] == "seed"
    assert report["completed"] == 2 and report["failed"] == 0
    for key in ("mean_rop_m_per_s", "stick_slip_severity", "mean_wob_n"):
        assert math.isfinite(report["metrics"][key]["mean"]), key
    group = zarr.open_group(store=str(path), mode="r")
    assert group.attrs["nonlinear_forces"] is True
    assert group.attrs["kinematics"] == "seed"
    opts = group.attrs["drillopt_study"]["options"]
    assert opts["nonlinear"] is True and opts["kinematics"] == "seed"
    assert opts["initial_twist"] == 0.0
    # the store's spec reads back as the study (the options the workers got)
    res = MonteCarloResult.load(path)
    study = res.study
    assert study.options.nonlinear is True and study.options.kinematics == "seed"
    assert study.key() == group.attrs["study_key"]
    assert res.summary()["nonlinear_forces"] is True


def test_montecarlo_without_the_flag_records_off(tmp_path):
    report = _run_quiet([*MC, "--store", str(tmp_path / "linear.zarr")])
    assert report["nonlinear_forces"] is False
    assert report["kinematics"] == "consistent"
    group = zarr.open_group(store=str(tmp_path / "linear.zarr"), mode="r")
    assert group.attrs["nonlinear_forces"] is False
    assert group.attrs["drillopt_study"]["options"]["nonlinear"] is None  # the case decides


@pytest.mark.parametrize(
    ("flags", "field"),
    [
        # the store: --nonlinear --kinematics seed; None (the case's) is neither
        ([], "options.kinematics, options.nonlinear"),
        (["--kinematics", "seed"], "options.nonlinear"),
        (["--no-nonlinear", "--kinematics", "seed"], "options.nonlinear"),
        (["--nonlinear"], "options.kinematics"),  # the case's kinematics, not "seed"
        (["--nonlinear", "--kinematics", "consistent"], "options.kinematics"),
    ],
)
def test_resume_refuses_another_nonlinear_setting(nonlinear_store, capsys, flags, field):
    path, _ = nonlinear_store
    before = _store_arrays(path)
    code = main([*MC, *flags, "--store", str(path), "--resume"])
    cap = capsys.readouterr()
    assert code == 2
    assert cap.out == ""
    assert "resume:" in cap.err and "holds another study" in cap.err
    assert cap.err.rstrip().endswith(f"differing fields: {field}"), cap.err
    after = _store_arrays(path)
    assert all(np.array_equal(before[k], after[k], equal_nan=True) for k in before)


def test_resume_with_the_same_setting_is_accepted(nonlinear_store, capsys):
    path, report = nonlinear_store
    before = _store_arrays(path)
    argv = [*MC, "--nonlinear", "--kinematics", "seed", "--store", str(path), "--resume"]
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["nonlinear_forces"] is True and again["completed"] == 2
    after = _store_arrays(path)
    assert all(np.array_equal(before[k], after[k], equal_nan=True) for k in before)


def test_study_spec_round_trips_the_new_options():
    case = load_case("ritto2009")
    for opts in (
        DynamicsOptions(t_end=0.1, nonlinear=True, kinematics="seed", initial_twist=0.02),
        DynamicsOptions(t_end=0.1, nonlinear=False),
        DynamicsOptions(t_end=0.1),
    ):
        study = MonteCarloStudy(case, sigma=5e3, samples=2, options=opts)
        spec = json.loads(json.dumps(study.spec()))  # as the Zarr attributes keep it
        back = MonteCarloStudy.from_spec(spec)
        assert back.options == opts
        assert back.key() == study.key()
    # the resolved values: the options', else the case's [model] table
    on_case = case.replace(model=ModelOptions(nonlinear_forces=True, kinematics="seed"))
    study = MonteCarloStudy(on_case, sigma=5e3, samples=2, options=DynamicsOptions(t_end=0.1))
    assert study.nonlinear_forces is True and study.kinematics == "seed"
    opts = DynamicsOptions(t_end=0.1, nonlinear=False, kinematics="consistent")
    study = MonteCarloStudy(on_case, sigma=5e3, samples=2, options=opts)
    assert study.nonlinear_forces is False and study.kinematics == "consistent"


def test_store_written_before_the_new_options_resumes(tmp_path):
    """A store whose spec has no nonlinear/kinematics/initial_twist options (written before
    they existed) holds the same study as one with their defaults: resume accepts it; a store
    that differs in another field is still refused, naming that field only."""
    case = load_case("ritto2009")
    study = MonteCarloStudy(
        case, sigma=5e3, samples=2, seed=2, batch=1, options=DynamicsOptions(t_end=0.05)
    )
    path = tmp_path / "old.zarr"
    run_montecarlo(study, path, executor="serial", compiler=None, max_batches=1)
    group = zarr.open_group(store=str(path), mode="r+")
    spec = dict(group.attrs["drillopt_study"])
    for name in ("nonlinear", "kinematics", "initial_twist"):
        del spec["options"][name]
    group.attrs.update({"drillopt_study": spec, "study_key": "written-by-an-older-drillopt"})
    with pytest.raises(ValueError, match=r"differing fields: seed$"):
        run_montecarlo(
            MonteCarloStudy(
                case, sigma=5e3, samples=2, seed=3, batch=1, options=DynamicsOptions(t_end=0.05)
            ),
            path,
            executor="serial",
            compiler=None,
            resume=True,
        )
    res = run_montecarlo(study, path, executor="serial", compiler=None, resume=True)
    assert res.complete and res.ok.all()
