"""Uncertain inputs other than the hook load: declarations, laws, where they enter p, and Monte
Carlo over them (drillopt.uq.inputs, MonteCarloStudy.inputs / design).

The runs here (0.4 s of simulated time) are on CasADi's virtual machine (``compiler=None``,
``--no-compile``): what is checked is where the inputs go and that two paths give the same
numbers, not the compiled code, whose bits equal the virtual machine's
(tests/test_dynamics_consistency.py, tests/test_lane_kernel.py). A run there takes 0.1 to 1 s;
compiling its kernel took 6 to 12 s (batches of 1 to 16, the states kept: 7.8 MB of C).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from drillopt.dynamics.simulation import simulate
from drillopt.dynamics.system import P_INDEX, DynamicsOptions
from drillopt.io.casefile import load_case
from drillopt.uq.inputs import apply_inputs, uncertain_input, uncertain_inputs
from drillopt.uq.maxent import BetaLaw, GammaLaw, TruncatedExponentialLaw, UniformLaw
from drillopt.uq.montecarlo import run_montecarlo
from drillopt.uq.study import MonteCarloStudy

SHORT = DynamicsOptions(dt=2e-3, t_end=0.4)


@pytest.fixture(scope="module")
def case():
    return load_case("ritto2009")


def test_laws_from_the_information_given():
    """Each declaration gets the maximum-entropy law of what it states, in SI."""
    u = uncertain_input({"parameter": "eccentricity", "support": ["0 mm", "10 mm"]})
    assert isinstance(u.law, UniformLaw) and u.law.support == (0.0, 0.01)
    u = uncertain_input({"parameter": "eccentricity", "support": ["0 mm", "10 mm"], "mean": "2 mm"})
    assert isinstance(u.law, TruncatedExponentialLaw)
    assert u.law.mean == pytest.approx(2e-3, rel=1e-12)
    u = uncertain_input(
        {"parameter": "formation_strength", "support": [0.8, 1.2], "mean": 1.0, "std": 0.05}
    )
    assert isinstance(u.law, BetaLaw) and u.law.std == pytest.approx(0.05)
    u = uncertain_input({"parameter": "stabilizer_stiffness", "mean": "17.5 MN/m", "cv": 0.2})
    assert isinstance(u.law, GammaLaw) and u.law.mean == pytest.approx(17.5e6)
    assert u.enters == "batch"
    assert uncertain_input({"parameter": "contact_friction", "support": [0, 0.1]}).enters == (
        "column"
    )


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ({"parameter": "density", "support": [1, 2]}, r"uncertain\[0\].parameter: got 'density'"),
        ({"parameter": "hook_load", "std": "5 kN"}, "hook load's Beta law is the study's sigma"),
        ({"parameter": "eccentricity", "support": ["0 mm"]}, r"support: got \['0 mm'\]"),
        ({"parameter": "eccentricity", "support": ["0 kN", "1 kN"]}, r"support\[0\]"),
        ({"parameter": "eccentricity", "mean": "1 mm", "sigma": 1}, r"uncertain\[0\].sigma"),
        ({"parameter": "eccentricity", "support": ["0 mm", "1 mm"], "mean": "2 mm"}, "mean"),
    ],
)
def test_bad_declarations_name_the_entry(entry, match):
    with pytest.raises(ValueError, match=match):
        uncertain_inputs([entry])


def test_repeated_parameter_refused():
    e = {"parameter": "contact_friction", "support": [0, 0.1]}
    with pytest.raises(ValueError, match=r"uncertain\[1\].parameter: got 'contact_friction' again"):
        uncertain_inputs([e, e])


def test_study_refuses_non_physical_supports(case):
    neg = uncertain_inputs([{"parameter": "rayleigh_mass", "support": ["-0.01 1/s", "0.01 1/s"]}])
    with pytest.raises(ValueError, match="rayleigh_mass: got a law with support from -0.01"):
        MonteCarloStudy(case, sigma=5e3, samples=4, options=SHORT, inputs=neg)


def test_apply_inputs_writes_the_entries_of_p(case):
    """Values land in their entries of p; the formation strength scales a2 and a4 (after a
    declared a2); the stabilizer stiffness becomes the factor on the case's."""
    from drillopt.dynamics.simulation import simulator

    sim = simulator(case, SHORT, compiler=None, compile_rollout=False)
    P = np.stack([sim.parameters()] * 2)
    ins = uncertain_inputs(
        [
            {"parameter": "formation_strength", "support": [0.5, 2]},
            {"parameter": "bit_rock_a2", "support": ["1e-8 m/(N*s)", "1e-7 m/(N*s)"]},
            {"parameter": "stabilizer_stiffness", "support": ["1 MN/m", "40 MN/m"]},
            {"parameter": "contact_friction", "support": [0, 1]},
        ]
    )
    vals = np.array([[2.0, 6e-8, 35e6, 0.3], [0.5, 4e-8, 17.5e6, 0.0]])
    Q = apply_inputs(case, P, ins, vals)
    assert Q[:, P_INDEX["bit_rock_a2"]] == pytest.approx([3e-8, 8e-8])
    a4 = case.bit_rock.a4
    assert Q[:, P_INDEX["bit_rock_a4"]] == pytest.approx([2 * a4, 0.5 * a4])
    assert Q[:, P_INDEX["stabilizer_stiffness_factor"]] == pytest.approx([2.0, 1.0])
    assert Q[:, P_INDEX["contact_friction"]] == pytest.approx([0.3, 0.0])
    untouched = [
        i
        for i in range(P.shape[1])
        if i
        not in {
            P_INDEX[k]
            for k in (
                "bit_rock_a2",
                "bit_rock_a4",
                "stabilizer_stiffness_factor",
                "contact_friction",
            )
        }
    ]
    np.testing.assert_array_equal(Q[:, untouched], P[:, untouched])


INPUTS = (
    {"parameter": "formation_strength", "support": [0.9, 1.1], "mean": 1.0, "std": 0.05},
    {"parameter": "contact_friction", "support": [0.0, 0.01], "mean": 5e-4},
    {"parameter": "eccentricity", "support": ["0 mm", "10 mm"], "mean": "2 mm"},
)


def test_montecarlo_draws_do_not_depend_on_order_batch_or_workers(case):
    """Realisation k's input values come from (seed, k, the input's name): the same whatever
    the order of the declarations and the batch; the metrics the same bits at any batch and
    on 1 or 2 workers."""
    ins = uncertain_inputs(INPUTS)
    a = MonteCarloStudy(case, sigma=5e3, samples=6, seed=4, options=SHORT, batch=4, inputs=ins)
    b = MonteCarloStudy(
        case, sigma=5e3, samples=6, seed=4, options=SHORT, batch=6, inputs=ins[::-1]
    )
    np.testing.assert_array_equal(a.input_values(), b.input_values()[:, ::-1])
    assert a.options.eccentricity_input  # an eccentricity input builds the unbalance term
    ra = run_montecarlo(a, executor="serial", compiler=None)
    rb = run_montecarlo(b, executor="processes", workers=2, compiler=None)
    for name in ("metric_mean_rop_m_per_s", "metric_max_lateral_displacement_m"):
        np.testing.assert_array_equal(ra.group[name][:], rb.group[name][:])
    for j, u in enumerate(ins):
        np.testing.assert_array_equal(ra.group[f"input_{u.parameter}"][:], a.input_values()[:, j])
    # the hook loads are those of the hook-load-only study (the same seed)
    c = MonteCarloStudy(case, sigma=5e3, samples=6, seed=4, options=SHORT)
    np.testing.assert_array_equal(a.hook_loads(), c.hook_loads())


def test_a_realisation_equals_a_single_run_with_its_values(case):
    """A realisation with a batch input (Rayleigh alpha: batches of one) equals
    :func:`simulate` with the same entries of p (bit for bit: the same kernel)."""
    ins = uncertain_inputs(
        [*INPUTS[:2], {"parameter": "rayleigh_mass", "support": ["0.005 1/s", "0.02 1/s"]}]
    )
    st = MonteCarloStudy(case, sigma=5e3, samples=3, seed=1, options=SHORT, batch=2, inputs=ins)
    assert st.single_batches
    res = run_montecarlo(st, executor="serial", compiler=None)
    from drillopt.dynamics.simulation import simulator

    sim = simulator(case, SHORT, compiler=None, compile_rollout=False)
    k = 2
    dev = float(res.hook_load_deviation[k])
    p = sim.parameters(hook_load_deviation=dev)
    p = apply_inputs(case, p[None, :], ins, st.input_values([k]))[0]
    one = sim.run(p)
    assert one.metrics()["mean_rop_m_per_s"] == res.group["metric_mean_rop_m_per_s"][k]
    # and the inputs change the run: the case's values give another ROP
    base = sim.run(sim.parameters(hook_load_deviation=dev))
    assert base.metrics()["mean_rop_m_per_s"] != one.metrics()["mean_rop_m_per_s"]


def test_design_rows_are_run_as_given(case):
    """A study with an explicit design runs its rows: W_0 and the values stored as given."""
    ins = uncertain_inputs([INPUTS[1]])
    w0 = case.hook_load.maximum - case.operating_point.bit_force
    rows = ((w0, 0.0), (w0 + 3e3, 0.005), (w0 - 2e3, 0.01))
    st = MonteCarloStudy(case, sigma=0.0, samples=3, options=SHORT, inputs=ins, design=rows)
    res = run_montecarlo(st, executor="serial", compiler=None)
    np.testing.assert_array_equal(res.hook_load, [r[0] for r in rows])
    np.testing.assert_array_equal(res.group["input_contact_friction"][:], [r[1] for r in rows])
    assert res.hook_load_deviation == pytest.approx([0.0, 3e3, -2e3])
    with pytest.raises(ValueError, match="samples: got 4, expected the design's 3 rows"):
        dataclasses.replace(st, samples=4)
    with pytest.raises(ValueError, match=r"design\[0\]: got \(1.0,\), expected 2 finite"):
        dataclasses.replace(st, design=((1.0,), (1.0,), (1.0,)))


def test_sigma_zero_keeps_the_hook_load_at_its_mean(case):
    st = MonteCarloStudy(case, sigma=0.0, samples=3, options=SHORT)
    assert np.all(st.hook_loads() == st.mean_hook_load)
    with pytest.raises(ValueError, match="sigma: got -1.0"):
        MonteCarloStudy(case, sigma=-1.0, samples=3, options=SHORT)


def test_stabilizer_factor_on_the_fixed_basis(case):
    """The stabilizers' stiffness factor moves the reduced stiffness by (s - 1) phi^T K_stab phi:
    at s = 1 the case's matrices, and the lateral frequencies rise with s."""
    from drillopt.reduced.model import build_model

    red = build_model(case).reduced
    assert red.stiffness_stab is not None
    K1 = red.stiffness_0
    K2 = red.stiffness_0 + (2.0 - 1.0) * red.stiffness_stab
    lat = [i for i, t in enumerate(red.types) if t == "lateral"]
    w1 = np.linalg.eigvalsh(K1[np.ix_(lat, lat)])
    w2 = np.linalg.eigvalsh(K2[np.ix_(lat, lat)])
    assert np.all(w2 >= w1 - 1e-9 * np.abs(w1).max()) and np.any(w2 > w1 * (1 + 1e-6))
    assert math.isfinite(float(np.abs(red.stiffness_stab).max()))


def test_simulate_with_unbalance_input_equals_the_case_eccentricity(case):
    """With eccentricity_input the unbalance term reads e from p: e = 5 mm in p gives the
    same bits as the case's 5 mm eccentricity."""
    opts = dataclasses.replace(SHORT, eccentricity=5e-3)
    a = simulate(case, opts, compiler=None)
    from drillopt.dynamics.simulation import simulator

    sim = simulator(case, dataclasses.replace(SHORT, eccentricity_input=True), compiler=None)
    p = sim.parameters()
    p[P_INDEX["eccentricity"]] = 5e-3
    b = sim.run(p)
    da, db = a.dataset["lateral_displacement"].values, b.dataset["lateral_displacement"].values
    np.testing.assert_array_equal(da, db)
    np.testing.assert_array_equal(a.dataset["rop"].values, b.dataset["rop"].values)
    assert np.nanmax(da) > 0


def test_cli_montecarlo_inputs(tmp_path, capsys):
    """``drillopt montecarlo --inputs FILE`` draws the file's [[uncertain]] inputs: their laws
    and sample statistics in the JSON; a bad entry names the file and the entry."""
    import json

    from drillopt.cli.app import main

    f = tmp_path / "inputs.toml"
    f.write_text(
        '[[uncertain]]\nparameter = "formation_strength"\nsupport = [0.9, 1.1]\n'
        '[[uncertain]]\nparameter = "eccentricity"\nsupport = ["0 mm", "4 mm"]\n'
    )
    args = ["montecarlo", "--samples", "3", "--sigma", "5 kN", "--t-end", "0.4"]
    args += ["--executor", "serial", "--no-compile", "--json", "--quiet", "--inputs", str(f)]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["inputs"]) == {"formation_strength", "eccentricity"}
    assert d["inputs"]["eccentricity"]["law"]["upper"] == pytest.approx(4e-3)
    assert 0.9 <= d["inputs"]["formation_strength"]["sample_mean"] <= 1.1
    f.write_text('[[uncertain]]\nparameter = "eccentricity"\nsupport = ["0 mm", "4 kN"]\n')
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--inputs" in err and "uncertain[0].support[1]" in err
    assert main([*args[:-1], str(tmp_path / "missing.toml")]) == 2
    assert "expected a TOML file with [[uncertain]] tables" in capsys.readouterr().err


def test_case_file_declares_inputs(tmp_path, capsys):
    """A case's [[uncertain]] tables: kept by load_case and written back by case_to_dict, read
    into laws by case_inputs, taken by drillopt montecarlo, replaced by a study's of the same
    parameter; a table without a parameter refused by name."""
    import json

    from drillopt.cli.app import main
    from drillopt.io.casefile import CaseError, case_to_dict, load_case
    from drillopt.uq.inputs import case_inputs, merged_inputs

    raw = case_to_dict(load_case("ritto2009"))
    raw["uncertain"] = [
        {"parameter": "contact_friction", "support": [0.0, 0.01]},
        {"parameter": "formation_strength", "support": [0.9, 1.1]},
    ]
    case = load_case(raw)
    assert load_case(case_to_dict(case)) == case
    ins = case_inputs(case)
    assert [u.parameter for u in ins] == ["contact_friction", "formation_strength"]
    study = uncertain_inputs([{"parameter": "formation_strength", "support": [0.5, 1.5]}])
    both = merged_inputs(ins, study)
    assert [u.parameter for u in both] == ["contact_friction", "formation_strength"]
    assert both[1].law.support == (0.5, 1.5)
    import tomli_w

    f = tmp_path / "case.toml"
    f.write_bytes(tomli_w.dumps(case_to_dict(case)).encode())
    args = ["montecarlo", str(f), "--samples", "2", "--sigma", "5 kN", "--t-end", "0.4"]
    assert main([*args, "--executor", "serial", "--no-compile", "--json", "--quiet"]) == 0
    assert set(json.loads(capsys.readouterr().out)["inputs"]) == {
        "contact_friction",
        "formation_strength",
    }
    raw["uncertain"] = [{"support": [0, 1]}]
    with pytest.raises(CaseError, match=r"uncertain\[0\]"):
        load_case(raw)


def test_montecarlo_stresses_metric_equals_run_stresses():
    """``stresses=True``: each realisation's ``max_von_mises_pa`` is the largest von Mises
    stress of :func:`drillopt.lateral.stress.run_stresses` on the same run (its states kept),
    bit for bit, over the study's window; with the unbalance the string bends (more than the
    axial stress alone)."""
    from drillopt.dynamics.simulation import simulator
    from drillopt.lateral.stress import run_stresses

    case = load_case("ritto2009_unbalanced")
    st = MonteCarloStudy(
        case, sigma=5e3, samples=2, seed=3, options=SHORT, window=(0.2, 0.4), stresses=True
    )
    res = run_montecarlo(st, executor="serial", compiler=None)
    vm = res.metrics()["max_von_mises_pa"]
    sim = simulator(case, SHORT, compiler=None, compile_rollout=False)
    for k in range(2):
        p = sim.parameters(hook_load_deviation=float(res.hook_load_deviation[k]))
        one = sim.run(p, keep_states=True)
        ref = run_stresses(one, sim.model, window=(0.2, 0.4))
        assert vm[k] == float(ref.max_von_mises.max())
    plain = MonteCarloStudy(case, sigma=5e3, samples=2, seed=3, options=SHORT)
    assert (
        "max_von_mises_pa" not in run_montecarlo(plain, executor="serial", compiler=None).metrics()
    )
