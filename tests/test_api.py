"""The public API (``import drillopt as do``): the CLI's verbs, quantities with units.

- a quantity given as text, as a pint quantity or as an SI number gives the same bits;
- the API and the command line give the same numbers for the same inputs;
- bad values are refused with the argument's name, the value and what was expected.

The runs are on CasADi's virtual machine (tests/conftest.py, ``virtual_machine``): the module
checks the API's readers and its plumbing to the verbs, not the compiled kernels, whose bits
equal the virtual machine's (tests/test_dynamics_consistency.py, tests/test_lane_kernel.py).
"""

from __future__ import annotations

import json
import math

import pytest

import drillopt as do
from drillopt.cli import main
from drillopt.io.inputs import (
    as_si,
    bit_force,
    hook_load_sigma,
    inlet_velocity,
    rotary_speed,
    window,
)

pytestmark = pytest.mark.usefixtures("virtual_machine")


@pytest.fixture(scope="module")
def case():
    return do.load_case("ritto2009")


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in a
    )


def test_quantities_in_any_form_give_the_same_si_value():
    q = do.ureg.Quantity
    assert as_si("100 kN", "N", "wob", "100 kN") == 1e5
    assert as_si(q(100, "kN"), "N", "wob", "100 kN") == 1e5
    assert as_si(1e5, "N", "wob", "100 kN") == 1e5
    assert as_si("22.480894309971 klbf", "N", "wob", "100 kN") == pytest.approx(1e5, rel=1e-12)
    assert rotary_speed(120) == rotary_speed("120 rpm") == rotary_speed(q(120, "rpm"))
    assert rotary_speed("2 rev/s") == pytest.approx(4 * math.pi, rel=1e-15)


def test_flow_as_a_rate_or_a_velocity(case):
    area = case.sections[0].inner_area
    assert inlet_velocity("1.5 m/s", case) == 1.5
    q = do.ureg.Quantity(1.5 * area, "m^3/s")
    assert inlet_velocity(q, case) == pytest.approx(1.5, rel=1e-15)
    # a plain number could be a rate or a velocity: refused, not guessed
    with pytest.raises(do.UnitError, match="flow: got 1.5, expected a flow rate"):
        inlet_velocity(1.5, case)
    assert inlet_velocity("500 gpm", case) == pytest.approx(500 * 3.785411784e-3 / 60 / area)


def test_hook_load_sets_the_bit_force(case):
    w = 985e3  # the model's weight with the bit off bottom: f_c = W - hook load
    assert bit_force(hook_load="885 kN", weight=w) == pytest.approx(w - 885e3)
    assert bit_force() is None
    with pytest.raises(do.UnitError, match="hook_load: got '2000 kN', expected at most"):
        bit_force(hook_load="2000 kN", weight=w)
    with pytest.raises(do.UnitError, match="wob and hook_load: got both"):
        bit_force(wob="10 kN", hook_load="900 kN", weight=w)


def test_sigma_as_a_force_or_a_share_of_the_mean():
    assert hook_load_sigma("5 kN", 978e3) == 5e3
    assert hook_load_sigma("0.5 %", 1e6) == pytest.approx(5e3)
    assert hook_load_sigma("delta=0.005", 1e6) == pytest.approx(5e3)
    assert hook_load_sigma(5e3, 978e3) == 5e3
    for bad in ("-5 %", "0 kN", -1.0):
        with pytest.raises(do.UnitError, match="expected a standard deviation > 0"):
            hook_load_sigma(bad, 978e3)


def test_window_reads_times_from_zero():
    assert window(("0", "5 s")) == (0.0, 5.0)
    assert window((2, "3000 ms")) == (2.0, 3.0)
    for bad in (("5", "2"), ("-1", "2"), (1,), "10"):
        with pytest.raises(do.UnitError, match="window: got"):
            window(bad)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"wob": "100 kg"}, "wob: got '100 kg', expected a quantity with units of N"),
        ({"wob": "-5 kN"}, "wob: got '-5 kN', expected a force >= 0"),
        ({"rpm": 0}, "rpm: got 0, expected a rotary speed > 0"),
        ({"rpm": "3 m"}, "rpm: got '3 m'"),
        ({"flow": "3 kg"}, "flow: got '3 kg'"),
        ({"t_end": "-1 s"}, "t_end: got '-1 s', expected a time > 0 s"),
        ({"dt": [1]}, "dt: got [1], expected a quantity"),
    ],
)
def test_bad_values_are_named(case, kwargs, message):
    with pytest.raises(do.UnitError) as err:
        do.simulate(case, **kwargs)
    assert message in str(err.value)


def test_units_and_si_give_the_same_run(case):
    a = do.simulate(case, wob="100 kN", rpm=120, flow="1.5 m/s", t_end="1 s", dt="2 ms")
    b = do.simulate(
        case,
        wob=1e5,
        rpm="120 rpm",
        flow=do.ureg.Quantity(1.5 * case.sections[0].inner_area, "m^3/s"),
        t_end=1.0,
        dt=0.002,
    )
    assert isinstance(a, do.Result)
    assert _same(a.metrics(), b.metrics())


def test_api_and_command_line_agree(case, capsys):
    res = do.simulate("ritto2009", wob="90 kN", rpm=150, t_end="2 s", start="steady")
    code = main(
        [
            "simulate",
            "--wob",
            "90 kN",
            "--rpm",
            "150",
            "--t-end",
            "2",
            "--start",
            "steady",
            "--json",
            "--quiet",
        ]
    )
    assert code == 0
    cli = json.loads(capsys.readouterr().out)
    m = res.metrics()
    for key in ("stick_slip_severity", "mean_rop_m_per_s", "max_wob_n", "max_iterations"):
        assert cli[key] == m[key], key
    summary = do.modes(case)
    assert main(["modes", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(summary.to_dict()))


def test_montecarlo_seed_gives_the_same_numbers_whatever_the_executor(case):
    kw = {"samples": 3, "sigma": "5 kN", "seed": 7, "t_end": "0.5 s", "batch": 2}
    serial = do.montecarlo(case, executor="serial", **kw)
    procs = do.montecarlo(case, executor="processes", workers=2, **kw)
    assert serial.seed == procs.seed == 7
    for name, v in serial.metrics().items():
        assert v.tolist() == procs.metrics()[name].tolist(), name


@pytest.mark.parametrize("verb", ["simulate", "montecarlo"])
def test_the_command_line_reads_its_values_as_the_api(verb, capsys):
    """Both verbs read --hook-load (and every setpoint) with the API's readers and messages."""
    extra = ["--samples", "2", "--sigma", "5 kN"] if verb == "montecarlo" else []
    assert main([verb, "--hook-load", "2000 kN", "--quiet", *extra]) == 2
    err = capsys.readouterr().err
    assert "--hook-load: got '2000 kN', expected at most W = 985.357 kN" in err
    assert main([verb, "--rpm", "0", "--quiet", *extra]) == 2
    assert "--rpm: got '0', expected a rotary speed > 0" in capsys.readouterr().err
