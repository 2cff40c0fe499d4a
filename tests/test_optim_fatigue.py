"""The fatigue limit (docs/optimization.md "Lateral limits"): the study-file table, the
evaluator's damage rates against ``simulate --stresses`` of each scenario's run, the refusal of
the gradient-based solvers, a derivative-free solve that the limit stops, and the Monte Carlo
and out-of-sample figures. Runs of the collar-eccentricity case ``ritto2009_unbalanced`` (the
collars whirl: a bending stress with cycles), 1 s from the steady start, on CasADi's virtual
machine."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import tomllib

from drillopt.dynamics.simulation import simulator
from drillopt.lateral.stress import run_stresses
from drillopt.optim.formulation import Formulation
from drillopt.optim.limits import FATIGUE
from drillopt.optim.problem import ScenarioEvaluator, fatigue_runner
from drillopt.optim.run import optimize, out_of_sample
from drillopt.optim.studyfile import load_study, study_to_dict
from drillopt.uq.montecarlo import MonteCarloStudy, run_montecarlo

STUDY_FILE = Path(__file__).resolve().parents[1] / "studies" / "robust_vs_nominal.toml"
T_END, WINDOW_START = 1.0, 0.5
#: the limit's factor in these tests (a connection's k_t)
SCF = 1.3


def study_data(**limits) -> dict:
    """The shipped study on the unbalanced case, 1 s runs, window [0.5, 1] s, 2 Gauss nodes."""
    data = tomllib.loads(STUDY_FILE.read_text(encoding="utf-8"))
    data["case"] = "ritto2009_unbalanced"
    data["simulation"].update(t_end=f"{T_END} s", window_start=f"{WINDOW_START} s")
    data["scenarios"].update(rule="gauss", n=2)
    data.setdefault("limits", {}).update(limits)
    return data


@pytest.fixture(scope="module")
def study():
    return load_study(study_data(fatigue={"enabled": True, "max": "2e-4 1/h", "scf": SCF}))


@pytest.fixture(scope="module")
def evaluation(study):
    """The robust evaluator (values only) and its evaluation at the start point."""
    ev = ScenarioEvaluator.from_study(study, compiler=None, derivatives=False)
    z0 = study.start_point()
    return ev, z0, ev.evaluate(z0, derivatives=False)


def test_study_file_fatigue_table(study):
    """[limits.fatigue] reads a damage rate per hour into SI (1/s), its factor and risk
    measure; the study round-trips; off by default (the shipped study builds no runner)."""
    lim = study.limit("fatigue")
    assert (lim.enabled, lim.form, lim.beta, lim.scf) == (True, "cvar", 0.9, SCF)
    assert lim.max == pytest.approx(2e-4 / 3600.0, rel=1e-12)
    assert load_study(study_to_dict(study)) == study
    chance = load_study(study_data(fatigue={"enabled": True, "form": "chance", "eps": 0.2}))
    lim = chance.limit("fatigue")
    assert (lim.form, lim.eps, lim.max) == ("chance", 0.2, pytest.approx(FATIGUE.file.max))
    shipped = load_study(STUDY_FILE)
    assert not shipped.limit("fatigue").enabled
    assert fatigue_runner(shipped, None, 2) is None


def test_gradient_based_solvers_are_refused(study):
    """Ipopt and the SCP need gradients the rainflow damage does not have: refused before any
    build, naming the limit and the solver to use."""
    for solver in ("ipopt", "scp"):
        with pytest.raises(ValueError) as err:
            optimize(study, solver=solver)
        msg = str(err.value)
        assert "[limits.fatigue]" in msg and "'cobyqa'" in msg and repr(solver) in msg, msg


def test_damage_rates_equal_simulate_stresses_of_each_scenario(study, evaluation):
    """Scenario k's damage rate in the evaluation is the largest damage rate along the string
    of run_stresses of the same run simulated alone (its p: the setpoint and its hook-load
    deviation), with the limit's factor: the same number (1e-12 relative; measured equal);
    the limit's value is it per second."""
    ev, z0, e0 = evaluation
    model = ev.model
    sim = simulator(study.case, study.dynamics_options(), model=model, compiler=None)
    dmg = e0.values["fatigue_damage_per_hour"]
    assert dmg.shape == (2,) and np.all(dmg > 0)  # the collars' bending cycles: not vacuous
    for k, dev in enumerate(e0.scenarios.deviations):
        p = sim.parameters(float(z0[0]), float(z0[2]), float(z0[1]), float(dev))
        run = sim.run(p, keep_states=True)
        st = run_stresses(run, model, window=study.window, scf=SCF)
        assert dmg[k] == pytest.approx(st.summary()["fatigue_damage_per_hour"], rel=1e-12)
    np.testing.assert_array_equal(e0.limit("fatigue").value, dmg / 3600.0)
    np.testing.assert_array_equal(e0.limit("fatigue").exact, dmg / 3600.0)


def test_the_limit_has_no_gradient(evaluation):
    """An evaluation with gradients asks the kind for them: the error names the solver."""
    _, _, e0 = evaluation
    with pytest.raises(ValueError, match="cobyqa"):
        FATIGUE.gradient(e0)


def test_a_derivative_free_solve_stops_on_the_fatigue_limit(study, evaluation):
    """With the bound at half the start point's CVaR of the damage rate (the start breaks it),
    COBYQA (12 evaluations) ends where the fatigue limit holds and sets the speed: 2 % more
    rpm at the same bit force and flow would drill faster and break it (the damage rate grows
    steeply with the speed here: 1.3e-15, 4.4e-14 and 4e-12 per hour at 60, 120 and 200 rpm,
    80 kN). Measured: the 10th evaluation lands on the limit (97.5 kN, 1.02 m/s, 98.3 rpm, the
    CVaR 0.92 of the bound, 2 % more rpm 1.014 of it): caps of 10, 12 and 15 evaluations end
    there; a cap of 30 ends further along the limit (0.99 of the bound, 2 % more rpm 1.039)."""
    ev, z0, e0 = evaluation
    K = e0.weights.size
    form0 = Formulation.from_study(study, K)
    fat = next(lim for lim in form0.limits if lim.name == "fatigue")
    cvar0 = float(form0.report(e0)["limits"]["fatigue"]["measure"])
    assert cvar0 > 0
    tight = dataclasses.replace(fat, max=0.5 * cvar0)
    lims = tuple(tight if lim.name == "fatigue" else lim for lim in study.limits)
    st = dataclasses.replace(study, limits=lims)
    st = dataclasses.replace(st, solver=dataclasses.replace(st.solver, cobyqa_max_evaluations=12))
    ev.study = st
    res, _ = optimize(st, solver="cobyqa", evaluator=ev)
    form = Formulation.from_study(st, K)
    rep = form.report(ev.evaluate(res.z, derivatives=False))
    assert rep["limits"]["fatigue"]["measure"] <= tight.max * (1 + 1e-3)
    assert res.z[2] < z0[2]  # slower than the start
    up = res.z.copy()
    up[2] *= 1.02
    rep_up = form.report(ev.evaluate(up, derivatives=False))
    assert rep_up["expected_rop_m_per_s"] > rep["expected_rop_m_per_s"]
    assert rep_up["limits"]["fatigue"]["measure"] > tight.max


def test_montecarlo_and_out_of_sample_fatigue(study, evaluation):
    """MonteCarloStudy(fatigue=True): each realisation's damage rate and hot spot are
    run_stresses' of its run (1e-12 relative); its key is unchanged without it; the
    out-of-sample check reports the damage rates and P(rate > bound) of its samples."""
    ev, z0, _ = evaluation
    opts = study.dynamics_options()
    kw = dict(samples=3, seed=5, options=opts, window=study.window, batch=4)
    f_c, u, omega = (float(x) for x in z0)
    setpoint = dict(bit_force=f_c, inlet_velocity=u, rotary_speed=omega)
    mc = MonteCarloStudy(ev.model.case, sigma=5e3, fatigue=True, **kw, **setpoint)
    assert mc.stresses and mc.spec()["fatigue"] is True
    plain = MonteCarloStudy(ev.model.case, sigma=5e3, **kw, **setpoint)
    assert "fatigue" not in plain.spec()
    res = run_montecarlo(mc, None, executor="serial", compiler=None)
    met = res.metrics()
    sim = simulator(ev.model.case, opts, model=ev.model, compiler=None)
    dev = res.hook_load_deviation
    for k in range(3):
        run = sim.run(sim.parameters(f_c, omega, u, float(dev[k])), keep_states=True)
        summ = run_stresses(run, ev.model, window=study.window).summary()
        assert met["fatigue_damage_per_hour"][k] == pytest.approx(
            summ["fatigue_damage_per_hour"], rel=1e-12
        )
        assert met["fatigue_hot_spot_x_m"][k] == summ["fatigue_hot_spot_x_m"]
        assert met["max_von_mises_pa"][k] == pytest.approx(summ["max_von_mises_pa"], rel=1e-12)
    oos = out_of_sample(study, z0, samples=4, seed=9, executor="serial", compiler=None)
    dmg = np.asarray(oos["fatigue_damage_samples_per_hour"])
    bound = study.limit("fatigue").max
    assert dmg.size == oos["completed"] == 4
    assert oos["max_fatigue_damage_per_hour"] == dmg.max() > 0
    assert oos["p_fatigue"] == np.mean(dmg / 3600.0 > bound)
