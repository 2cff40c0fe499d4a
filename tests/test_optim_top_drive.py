"""The optimiser's top-drive side (docs/optimization.md "Limits" and "Decision variables"): the
top-drive torque, power and MSE quantities against the run's metrics, their limit kinds, the
top drive's gains as decisions in study files, and the evaluator's gradients along the gains
against finite differences. On CasADi's virtual machine (tests/conftest.py): the runs are short
and the checks compare code paths, not compiled code."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import tomllib

from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import DynamicsOptions
from drillopt.io.casefile import load_case
from drillopt.optim.limits import MSE, TOP_DRIVE_POWER, TOP_DRIVE_TORQUE
from drillopt.optim.problem import ScenarioEvaluator
from drillopt.optim.quantities import QUANTITIES, Window, quantity_function
from drillopt.optim.run import case_with_gains, setpoint_dict
from drillopt.optim.study import StudyError
from drillopt.optim.studyfile import load_study, study_to_dict
from drillopt.reduced.model import build_model

STUDY_FILE = Path(__file__).resolve().parents[1] / "studies" / "robust_vs_nominal.toml"
#: the run's metric of each quantity
METRIC = {
    "top_drive_torque_max": "max_top_drive_torque_n_m",
    "top_drive_power_max": "max_top_drive_power_w",
    "mse": "mean_mse_pa",
    "rop": "mean_rop_m_per_s",
}

#: every run on the virtual machine, worker processes included (tests/conftest.py)
pytestmark = pytest.mark.usefixtures("virtual_machine")


@pytest.fixture(scope="module")
def seed():
    case = load_case("ritto2009")
    return case, build_model(case)


@pytest.mark.parametrize("top_drive", ["ideal", "soft"])
def test_quantities_equal_the_run_metrics(seed, top_drive):
    """The quantity Function's top-drive torque and power maxima and its MSE equal the
    kernel's window metrics of the same run (another code path: the rollout Function and a
    reduction over its series against the kernel's running accumulators): to 1e-12 relative
    (the sums are formed in another order; the maxima are the same numbers)."""
    case, model = seed
    opts = DynamicsOptions(t_end=1.0, top_drive=top_drive)
    sim = simulator(case, opts, model=model, compile_rollout=False)
    p = sim.parameters(bit_force=90e3)
    met = sim.run(p).metrics(window=(0.5, 1.0))
    fun = quantity_function(sim.system, sim.symbolic, Window(0.5, 1.0, opts.dt), 0.1, 100.0)
    q = dict(zip(QUANTITIES, np.array(fun(p)).ravel(), strict=True))
    for name, metric in METRIC.items():
        assert q[name] == pytest.approx(met[metric], rel=1e-12, abs=0), name
    assert q["top_drive_torque_max"] > 1e3 and q["mse"] > 1e6  # not vacuous
    # the smooth maxima are upper bounds within tau log 2N of the exact ones
    n = 2 * round(0.5 / opts.dt)
    for name, tau in (("top_drive_torque_max", 5.0), ("top_drive_power_max", 50.0)):
        excess = q[f"{name}_smooth"] - q[name]
        assert 0 < excess <= tau * np.log(n), name


def _study_data(**decisions) -> dict:
    data = tomllib.loads(STUDY_FILE.read_text(encoding="utf-8"))
    data["decision"].update(decisions)
    return data


KP = {"lower": "0 kN*m*s", "upper": "2 kN*m*s"}
KI = {"lower": "1 kN*m", "upper": "40 kN*m", "start": "10 kN*m"}


def test_gain_decisions_need_a_controlled_top_drive():
    """A gain decision with the seed's ideal top drive is refused with the field named."""
    with pytest.raises(StudyError) as err:
        load_study(_study_data(top_drive_kp=KP))
    msg = str(err.value)
    assert "decision.top_drive_kp" in msg and "controlled" in msg and "'ideal'" in msg


def test_gain_decisions_in_a_study_file(seed):
    """[decision.top_drive_kp/ki] with [simulation] top_drive = "soft": the decisions follow
    the three setpoints in the model's order, k_p starts at the soft tuning (clipped into its
    bounds), k_i at its given start; the study round-trips through its file mapping."""
    case, model = seed
    data = _study_data(top_drive_kp=KP, top_drive_ki=KI)
    data["simulation"]["top_drive"] = "soft"
    study = load_study(data)
    assert [d.name for d in study.decisions] == [
        "bit_force",
        "inlet_velocity",
        "rotary_speed",
        "top_drive_kp",
        "top_drive_ki",
    ]
    assert study.parameter_indices() == (0, 1, 2, 4, 5)
    sim = simulator(case, DynamicsOptions(top_drive="soft"), model=model, compile_rollout=False)
    soft_kp = sim.system.gains[0]
    assert 0 < soft_kp < 2e3  # inside the bounds: the start is the soft k_p itself
    np.testing.assert_array_equal(study.start_point()[3:], [soft_kp, 10e3])
    lo, hi = study.bounds()
    np.testing.assert_array_equal(lo[3:], [0.0, 1e3])
    np.testing.assert_array_equal(hi[3:], [2e3, 40e3])
    assert study.dynamics_options().top_drive == "soft"
    again = load_study(study_to_dict(study))
    assert again == study
    # the setpoint report and the Monte Carlo case carry the gains
    z = np.r_[study.start_point()[:3], 1.5e3, 20e3]
    sp = setpoint_dict(z, study.case, ["top_drive_kp", "top_drive_ki"])
    assert sp["top_drive_kp_n_m_s_per_rad"] == 1.5e3 and sp["top_drive_ki_n_m_per_rad"] == 20e3
    td = case_with_gains(study, z).top_drive
    assert (td.model, td.tuning, td.k_p, td.k_i) == ("controlled", "custom", 1.5e3, 20e3)
    # the custom case, simulated without the study's override, runs with these gains
    opts = study.dynamics_options(top_drive=None)
    rs = simulator(case_with_gains(study, z), opts, model=model, compile_rollout=False).system
    assert rs.gains == (1.5e3, 20e3)


def test_evaluator_gradients_along_the_gains(seed):
    """The evaluator's gradients w.r.t. free gains (seeds on p's rows 4 and 5) against central
    differences of its derivative-free evaluation, for the smooth quantities and the three
    top-drive limits; the limit kinds scale the quantities by the rig's ratings. Short runs
    (0.6 s, window [0.3, 0.6] s, 2 Gauss scenarios) on CasADi's virtual machine."""
    data = _study_data(top_drive_kp=KP, top_drive_ki=KI)
    data["simulation"].update(t_end="0.6 s", window_start="0.3 s", top_drive="soft")
    data["scenarios"].update(rule="gauss", n=2)
    for name in ("top_drive_torque", "top_drive_power", "mse"):
        data.setdefault("limits", {})[name] = {"enabled": True}
    study = load_study(data)
    ev = ScenarioEvaluator.from_study(study, compiler=None)
    z0 = study.start_point()
    e0 = ev.evaluate(z0)
    rig = study.case.rig
    np.testing.assert_array_equal(
        e0.limit(TOP_DRIVE_TORQUE).value,
        e0.values["top_drive_torque_max_smooth"] / rig.rated_torque,
    )
    np.testing.assert_array_equal(
        e0.limit(TOP_DRIVE_POWER).exact, e0.values["top_drive_power_max"] / rig.rated_power
    )
    np.testing.assert_array_equal(e0.limit(MSE).value, e0.values["mse"])
    for j, h in ((3, 1.0), (4, 10.0)):  # N m s/rad, N m/rad
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h
        zm[j] -= h
        ep, em = ev.evaluate(zp, derivatives=False), ev.evaluate(zm, derivatives=False)
        for name, grad in e0.gradients.items():
            fd = (ep.values[name] - em.values[name]) / (2 * h)
            scale = np.abs(e0.gradients[name]).max(axis=1) + 1e-300
            err = np.abs(fd - grad[:, j]) / scale
            assert err.max() <= 1e-5, (name, j, fd, grad[:, j])
        assert np.abs(e0.gradients["top_drive_torque_max_smooth"][:, j]).max() > 0
        for kind in (TOP_DRIVE_TORQUE, TOP_DRIVE_POWER, MSE):
            arr = e0.limit(kind)
            fd = (ep.limit(kind).value - em.limit(kind).value) / (2 * h)
            scale = np.abs(arr.gradient).max(axis=1) + 1e-300
            assert (np.abs(fd - arr.gradient[:, j]) / scale).max() <= 1e-5, (kind.name, j)


def test_gain_decisions_on_worker_processes():
    """With free gains (5 decisions) the scenarios on 2 worker processes give the same values
    and gradients as in this process, bit for bit (the seeds are cut per scenario by the
    number of decisions)."""
    data = _study_data(top_drive_kp=KP, top_drive_ki=KI)
    data["simulation"].update(t_end="0.4 s", window_start="0.2 s", top_drive="soft")
    data["scenarios"].update(rule="gauss", n=3)
    study = load_study(data)
    serial = ScenarioEvaluator.from_study(study, compiler=None)
    pooled = ScenarioEvaluator.from_study(study, compiler=None, workers=2)
    try:
        z = study.start_point()
        a, b = serial.evaluate(z), pooled.evaluate(z)
        for name in a.values:
            np.testing.assert_array_equal(a.values[name], b.values[name], err_msg=name)
        for name in a.gradients:
            assert a.gradients[name].shape == (3, 5)
            np.testing.assert_array_equal(a.gradients[name], b.gradients[name], err_msg=name)
    finally:
        pooled.pool.close()
