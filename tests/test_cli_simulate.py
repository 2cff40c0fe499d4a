"""The command line: ``drillopt simulate`` (short runs, in-process)."""

import importlib
import io
import json
import math
import re
from contextlib import nullcontext

import numpy as np
import pytest

from drillopt.cli import common, main
from drillopt.cli.common import progress
from drillopt.dynamics.results import Result
from drillopt.io.casefile import load_case

#: the module (``drillopt.dynamics`` exports a function of the same name)
sim = importlib.import_module("drillopt.dynamics.simulation")

SHORT = ["--t-end", "1", "--quiet"]
VM = [*SHORT, "--no-compile"]
#: keys of the JSON report that depend on the physics only (not on timings or file names)
PHYSICS = (
    "mean_rop_m_per_s",
    "stick_slip_severity",
    "stick_time_fraction",
    "mean_wob_n",
    "max_wob_n",
    "min_bit_speed_rad_per_s",
    "max_bit_speed_rad_per_s",
    "max_top_drive_torque_n_m",
    "max_iterations",
    "bit_force_n",
    "rotary_speed_rad_per_s",
    "inlet_velocity_m_per_s",
    "hook_load_n",
    "steps",
)


#: a private code-generation cache for this module (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("private_codegen_cache")


def _json(capsys, argv):
    code = main(["simulate", *argv, "--json"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    return json.loads(cap.out)  # stdout holds the JSON object and nothing else


def test_json_keys_and_values(capsys):
    out = _json(capsys, SHORT)
    case = load_case("ritto2009")
    for key in (
        "mean_rop_m_per_s",
        "stick_slip_severity",
        "stick_time_fraction",
        "mean_wob_n",
        "wall_time_s",
        "steps",
        "max_iterations",
        "bit_force_n",
        "rotary_speed_rad_per_s",
        "flow_rate_m3_per_s",
        "backend",
        "compile_time_s",
        "negative_rop_fraction",
        "max_top_drive_torque_n_m",
    ):
        assert key in out, key
    assert out["backend"] in ("compiled", "vm")
    assert out["steps"] == round(1.0 / out["dt_s"])
    assert out["t_end_s"] == pytest.approx(1.0)
    assert 0 < out["mean_rop_m_per_s"] < 0.01
    # one key per quantity: no ROP in m/h, no setpoint in kN, rpm or gpm beside the SI keys
    for key in ("rop_m_per_h", "mean_rop_m_per_h", "wob_kn", "wob_klbf", "rpm", "flow_gpm"):
        assert key not in out, key
    assert 0 <= out["stick_slip_severity"] <= 2
    assert 0 <= out["stick_time_fraction"] <= 1
    assert out["mean_wob_n"] == pytest.approx(case.operating_point.bit_force, rel=0.05)
    assert out["bit_force_n"] == case.operating_point.bit_force
    assert out["rotary_speed_rad_per_s"] == case.operating_point.rotary_speed
    q = case.fluid.inlet_velocity * case.sections[0].inner_area
    assert out["flow_rate_m3_per_s"] == pytest.approx(q, rel=1e-15)
    assert out["hook_load_n"] == pytest.approx(out["weight_n"] - case.operating_point.bit_force)
    assert out["hook_load_law"]["w0_n"] == case.hook_load.maximum - case.operating_point.bit_force
    assert 1 <= out["max_iterations"] <= 30 and out["unconverged_steps"] == 0
    assert out["wall_time_s"] > 0 and out["compile_time_s"] >= 0
    assert out["first_negative_rop_s"] is None  # NaN is written as null: strict JSON


def test_text_summary_units(capsys):
    assert main(["simulate", *VM]) == 0
    text = capsys.readouterr().out
    for word in ("m/h", "rpm", "kN", "L/min", "MPa", "stick-slip severity", "backend vm"):
        assert word in text, word
    for word in ("klbf", "ft/h", "gpm", "psi"):  # field units with --units field only
        assert word not in text, word


def test_plot_and_out(tmp_path, capsys):
    png, nc = tmp_path / "run.png", tmp_path / "run.nc"
    out = _json(capsys, [*VM, "--plot", str(png), "--out", str(nc)])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    res = Result.load(nc)
    assert res.steps == out["steps"]
    assert res.attrs["bit_force_n"] == out["bit_force_n"]
    m = res.metrics()
    for key in ("mean_rop_m_per_s", "stick_slip_severity", "mean_wob_n"):
        assert m[key] == out[key]  # the file reloads bit for bit


def test_wob_and_hook_load_are_the_same_setpoint(capsys):
    a = _json(capsys, [*VM, "--wob", "80 kN"])
    w = a["weight_n"]  # the model's: --hook-load H sets f_c = W - H
    b = _json(capsys, [*VM, "--hook-load", f"{w - 80e3!r} N"])
    assert b["bit_force_n"] == 80e3
    assert a["hook_load_n"] == pytest.approx(w - 80e3)
    for key in PHYSICS:
        assert a[key] == b[key], key


def test_driller_units(capsys):
    case = load_case("ritto2009")
    area = case.sections[0].inner_area
    out = _json(capsys, [*VM, "--wob", "20 klbf", "--flow", "400 gpm", "--rpm", "120"])
    assert out["bit_force_n"] == pytest.approx(20e3 * 4.4482216152605, rel=1e-9)
    assert out["inlet_velocity_m_per_s"] == pytest.approx(400 * 6.30901964e-5 / area, rel=1e-9)
    assert out["flow_rate_m3_per_s"] == pytest.approx(400 * 6.30901964e-5, rel=1e-9)
    assert out["rotary_speed_rad_per_s"] == pytest.approx(4 * math.pi)
    same = _json(
        capsys,
        [
            *VM,
            "--wob",
            "88.96443 kN",
            "--flow",
            f"{400 * 6.30901964e-5 / area} m/s",
            "--rpm",
            "2 rev/s",
            "--t-end",
            "1000 ms",
        ],
    )
    assert same["rotary_speed_rad_per_s"] == pytest.approx(4 * math.pi)
    assert same["inlet_velocity_m_per_s"] == pytest.approx(out["inlet_velocity_m_per_s"])
    assert same["steps"] == out["steps"]


def test_wob_and_hook_load_are_exclusive(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--wob", "100 kN", "--hook-load", "978 kN"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "--hook-load" in err and "--wob" in err and "not allowed" in err


@pytest.mark.parametrize(
    ("option", "value", "hint"),
    [
        ("--wob", "100 kNN", "unknown unit"),
        ("--wob", "100", "unit is required"),
        ("--wob", "100 kN*m", "force"),
        ("--wob", "-5 kN", ">= 0"),
        ("--hook-load", "978 m", "force"),
        ("--hook-load", "2000 kN", "the model's weight"),
        ("--rpm", "100 Hz", "hertz"),
        ("--rpm", "100 rmp", "did you mean"),
        ("--flow", "500 gmp", "did you mean 'gpm'"),
        ("--flow", "500", "unit is required"),
        ("--flow", "1.5 m", "inlet velocity"),
        ("--t-end", "2 m", "time"),
        ("--dt", "-0.001", "> 0"),
        ("--out", "run.h5", ".nc"),
    ],
)
def test_bad_value_names_option_and_value(capsys, option, value, hint):
    assert main(["simulate", *VM, option, value]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert option in cap.err and repr(value) in cap.err and hint in cap.err, cap.err


def test_divergence_saves_the_partial_result(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sim, "DIVERGENCE_LIMIT", 1e-300)  # every state "diverges" at once
    nc = tmp_path / "partial.nc"
    assert main(["simulate", *VM, "--json", "--out", str(nc)]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert "diverged" in cap.err and "partial result" in cap.err and str(nc) in cap.err
    res = Result.load(nc)
    assert res.steps == 0 and "diverged" in res.attrs["error"]


# ------------------------------------------------------------------------------------------------
# progress on stderr (drillopt.cli.common.progress)
# ------------------------------------------------------------------------------------------------


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _records(text: str) -> list[str]:
    """The states a bar drew: tqdm starts each with a carriage return; the last ends the line."""
    return [r for r in re.split(r"[\r\n]", text) if r]


def _positions(text: str) -> list[str]:
    return [re.search(r"\| (\S+/\S+) ", r).group(1) for r in _records(text)]


def test_progress_redraws_the_line_on_a_terminal_only(monkeypatch):
    """A terminal gets every state (one line redrawn in place); a log (not a terminal) only
    those an interval apart: here the first and the last, no flood of updates."""
    monkeypatch.setattr(common, "TERMINAL_INTERVAL_S", 0.0)
    monkeypatch.setattr(common, "LOG_INTERVAL_S", 1e9)
    drawn = {}
    for name, stream in (("terminal", _Terminal()), ("log", io.StringIO())):
        with progress(4.0, "s", desc="simulated", decimals=3, delay=0.0, file=stream) as bar:
            for t in np.arange(1, 5):
                bar(float(t), 4.0)
        drawn[name] = stream.getvalue()
    assert _positions(drawn["terminal"]) == [
        "0.000/4.000",
        "1.000/4.000",
        "2.000/4.000",
        "3.000/4.000",
        "4.000/4.000",
        "4.000/4.000",  # close draws the last state again and ends the line
    ]
    assert _positions(drawn["log"]) == ["0.000/4.000", "4.000/4.000"]
    for text in drawn.values():
        assert text.endswith("\n")
        assert "100.0%" in _records(text)[-1] and " s [" in _records(text)[-1]
    # the terminal's redraws overwrite one line; the log's stand on lines of their own
    assert drawn["terminal"].count("\n") == 1
    assert "\r" not in drawn["log"]
    assert drawn["log"].count("\n") == len(_records(drawn["log"])) == 2


def test_progress_silent_when_quiet_or_short():
    quiet = io.StringIO()
    with progress(4.0, "s", desc="simulated", delay=0.0, quiet=True, file=quiet) as bar:
        bar(4.0, 4.0)
    short = io.StringIO()
    with progress(4.0, "s", desc="simulated", delay=60.0, file=short) as bar:
        bar(4.0, 4.0)  # done before the delay: nothing shown, nothing to end
    assert quiet.getvalue() == short.getvalue() == ""


def test_progress_starts_at_initial_and_ends_an_unfinished_line():
    stream = io.StringIO()
    bar = progress(10, "realisations", desc="Monte Carlo", initial=4, delay=0.0, file=stream)
    bar(8, 10, 1.5)  # run_montecarlo's call: (stored, total, elapsed)
    bar.close()
    bar.close()  # a second close draws nothing more
    assert _positions(stream.getvalue()) == ["4/10", "8/10"]
    assert "40.0%" in _records(stream.getvalue())[0]
    assert "80.0%" in _records(stream.getvalue())[-1] and "realisations/s" in stream.getvalue()
    assert stream.getvalue().endswith("]\n")


def test_cli_progress_on_stderr_to_100_percent(monkeypatch, capsys):
    monkeypatch.setattr(common, "PROGRESS_DELAY_S", 0.0)
    assert main(["simulate", "--t-end", "1", "--no-compile", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["t_end_s"] == pytest.approx(1.0)  # stdout: the JSON object alone
    last = _records(cap.err)[-1]
    assert last.startswith("simulated: 100.0%") and "1.000/1.000 s" in last, cap.err
    assert cap.err.endswith("\n")
    assert main(["simulate", "--t-end", "1", "--no-compile", "--json", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["t_end_s"] == pytest.approx(1.0)
    assert cap.err == ""


def test_cli_progress_line_ended_before_the_error(capsys, monkeypatch):
    monkeypatch.setattr(common, "PROGRESS_DELAY_S", 0.0)
    monkeypatch.setattr(sim, "DIVERGENCE_LIMIT", 1e-300)
    assert main(["simulate", "--t-end", "1", "--no-compile"]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    assert re.search(r"\| 0\.000/1\.000 s \[[^\r\n]*\]\ndrillopt simulate: error: ", cap.err), (
        cap.err
    )


def test_cli_progress_line_ended_on_ctrl_c(capsys, monkeypatch):
    def interrupted(self, p=None, progress=None, keep_states=False):
        progress(0.25, 1.0)
        raise KeyboardInterrupt

    monkeypatch.setattr(common, "PROGRESS_DELAY_S", 0.0)
    monkeypatch.setattr(sim.Simulator, "run", interrupted)
    # main turns the interrupt into exit status 130 and one line, after the progress line
    assert main(["simulate", "--t-end", "1", "--no-compile"]) == 130
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.rstrip("\n").split("\n")
    assert lines[-1] == "drillopt simulate: interrupted by SIGINT", cap.err
    assert "0.250/1.000 s" in _records("\n".join(lines[:-1]) + "\n")[-1], cap.err


def test_top_drive_option_and_json(capsys):
    """``--top-drive soft``: the controlled top drive's tuning, the MSE and the top drive's
    maxima in the report; the ideal one's report says so (docs/model.md section 11). On the
    virtual machine: the option's way into the run and the report, not the compiled kernel
    (8 s to compile, tests/test_lane_kernel.py compiles the soft top drive's)."""
    soft = _json(capsys, [*VM, "--top-drive", "soft"])
    assert soft["top_drive"]["model"] == "controlled" and soft["top_drive"]["tuning"] == "soft"
    assert soft["top_drive"]["k_p_n_m_s_per_rad"] > 0 and soft["top_drive"]["k_i_n_m_per_rad"] > 0
    ideal = _json(capsys, VM)
    assert ideal["top_drive"] == {"model": "ideal"}
    for out in (soft, ideal):
        assert 0 < out["max_top_drive_torque_n_m"] < out["rated_torque_n_m"]
        assert 0 < out["max_top_drive_power_w"] < out["rated_power_w"]
        assert 1e7 < out["mean_mse_pa"] < 1e10  # of the order of the rock's strength
    # the ideal top drive turns at Omega exactly, the soft one yields to the string
    omega = ideal["rotary_speed_rad_per_s"]
    assert ideal["max_top_drive_power_w"] == pytest.approx(
        ideal["max_top_drive_torque_n_m"] * omega, rel=1e-9
    )
    assert soft["stick_slip_severity"] != ideal["stick_slip_severity"]


def test_bit_force_above_the_critical_is_refused_before_any_work(capsys, monkeypatch):
    """``--wob 300kN`` (2.9 f_c,cr) is refused like the case file refuses it, with the limit at
    the requested flow in the message, before the kernel is compiled (issue: it ran silently)."""

    def no_compile(*args, **kwargs):
        raise AssertionError("compiled before the setpoint was checked")

    monkeypatch.setattr(sim.Simulator, "engine", no_compile)
    assert main(["simulate", "--wob", "300kN", *SHORT]) == 2
    err = capsys.readouterr().err
    assert "--wob: got '300kN', expected a bit force below the critical bit force" in err
    assert "f_c,cr = 103.186 kN at inlet velocity 1.5 m/s" in err


def test_stresses_option(capsys):
    """--stresses adds the four figures of the stresses along the string to the report, equal to
    drillopt.lateral.run_stresses on the same run; without it they are not there."""
    from drillopt.dynamics.simulation import simulate
    from drillopt.dynamics.system import DynamicsOptions
    from drillopt.lateral.stress import run_stresses
    from drillopt.reduced.model import build_model

    argv = ["ritto2009_unbalanced", "--t-end", "0.6", "--quiet", "--no-compile"]
    out = _json(capsys, [*argv, "--stresses"])
    keys = ("max_von_mises_pa", "max_von_mises_x_m", "fatigue_damage_per_hour")
    assert all(k in out for k in (*keys, "fatigue_hot_spot_x_m"))
    case = load_case("ritto2009_unbalanced")
    model = build_model(case)
    res = simulate(case, DynamicsOptions(t_end=0.6), model=model, compiler=None, keep_states=True)
    expected = run_stresses(res, model).summary()
    for k in keys:
        assert out[k] == pytest.approx(expected[k], rel=1e-12), k
    assert out["max_von_mises_pa"] > 1e8  # the string's tension alone is some 150 MPa
    assert out["fatigue_sn_curve"] == "DNV-RP-C203 (2016) B1, in air"
    assert "max_von_mises_pa" not in _json(capsys, argv)


def test_stresses_go_into_the_saved_result(capsys, tmp_path):
    """--stresses --out: the per-point maxima and damage rates, and with --stress-nodes the
    stress series at those nodes, in the NetCDF file, equal to run_stresses; the options are
    checked before any run, each message naming the option."""
    from drillopt.dynamics.results import Result
    from drillopt.lateral.stress import run_stresses
    from drillopt.reduced.model import build_model

    path = tmp_path / "run.nc"
    argv = ["ritto2009_unbalanced", "--t-end", "0.6", "--quiet", "--no-compile", "--stresses"]
    out = _json(capsys, [*argv, "--stress-nodes", "40,56", "--out", str(path)])
    res = Result.load(path)
    ref = run_stresses(res, build_model(load_case("ritto2009_unbalanced")), nodes=(40, 56))
    np.testing.assert_array_equal(res["max_von_mises_pa"], ref.max_von_mises)
    np.testing.assert_array_equal(res["fatigue_damage_per_hour"], ref.damage_per_hour)
    np.testing.assert_array_equal(res["stress_point_x_m"], ref.x)
    np.testing.assert_array_equal(res["von_mises_pa_node56"], ref.series[56]["von_mises"])
    np.testing.assert_array_equal(res["fibre_stress_pa_node40"], ref.series[40]["fibre"])
    assert res["max_von_mises_pa"].max() == out["max_von_mises_pa"]
    assert res.attrs["stress_scf"] == 1.0 and res.attrs["stress_window_s"] == [0.0, 0.6]
    for bad, msg in (
        (["--stress-nodes", "3"], "--stress-nodes: got 3, expected it with --stresses"),
        (["--stresses", "--stress-nodes", "99"], "got node 99, expected a node index in [0, 57)"),
        (["--stresses", "--stress-nodes", "x"], "expected node indices >= 0"),
    ):
        args = [a for a in argv if a != "--stresses"] + bad
        with pytest.raises(SystemExit) if bad[-1] == "x" else nullcontext():
            assert main(["simulate", *args]) == 2
        assert msg in capsys.readouterr().err
