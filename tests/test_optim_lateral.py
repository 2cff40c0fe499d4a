"""The optimiser's lateral limits (docs/optimization.md "Lateral limits" and "Active limits"):
the contact-force and von Mises quantities against the simulation's own figures, their forward
tangents against central differences, the study-file tables, and the active limits of an
optimum. Runs of the collar-eccentricity case ``ritto2009_unbalanced`` (a lateral response:
the collars touch the wall), 1 s from the steady start, on CasADi's virtual machine."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import tomllib

from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import N_PARAMETERS, DynamicsOptions
from drillopt.fe.fluid import fluid_state
from drillopt.io.casefile import load_case
from drillopt.lateral.stress import run_stresses
from drillopt.optim.formulation import ACTIVE_TOL, Formulation
from drillopt.optim.lateralq import LATERAL_QUANTITIES, LateralSettings, stress_data
from drillopt.optim.limits import CONTACT_FORCE, LIMIT_KINDS, VON_MISES
from drillopt.optim.problem import ScenarioEvaluator, study_lateral
from drillopt.optim.quantities import QUANTITIES, Window, quantity_function, sensitivity_function
from drillopt.optim.risk import RISK_MEASURES
from drillopt.optim.study import Limit, StudyError
from drillopt.optim.studyfile import load_study, study_to_dict
from drillopt.reduced.model import build_model
from drillopt.reduced.prestress import true_axial_force

STUDY_FILE = Path(__file__).resolve().parents[1] / "studies" / "robust_vs_nominal.toml"
T_END = 1.0
LATERAL = (CONTACT_FORCE.name, VON_MISES.name)

#: every run on the virtual machine (tests/conftest.py): the simulator's kernel too, which
#: compiled otherwise (about 8 s of CPU from an empty cache) for the 1 s runs the checks compare
pytestmark = pytest.mark.usefixtures("virtual_machine")


@pytest.fixture(scope="module")
def unbalanced():
    case = load_case("ritto2009_unbalanced")
    model = build_model(case)
    opts = DynamicsOptions(t_end=T_END, start="steady")
    sim = simulator(case, opts, model=model, compile_rollout=False)
    return case, model, opts, sim


def _q(fun, p) -> dict[str, float]:
    return dict(zip(QUANTITIES, np.array(fun(p)).ravel(), strict=True))


def test_prestress_axial_force_is_affine_in_f_c_and_quadratic_in_the_flow(unbalanced):
    """N_0 = n00 - f_c + n02 U^2 (lateralq's module docstring) is the prestress's true axial
    force at any setpoint, to round-off."""
    case, model, _, _ = unbalanced
    sd = stress_data(model)
    for f_c, u in ((90e3, 1.5), (40e3, 2.7)):
        exact = true_axial_force(model.fe, f_c, fluid_state(case, model.fe.mesh, u)).ravel()
        ours = sd.n00 - f_c + sd.n02 * u * u
        assert np.max(np.abs(ours - exact)) <= 1e-12 * np.abs(exact).max()


@pytest.mark.parametrize("window", [(0.5, T_END), (0.0, T_END)], ids=["late", "from_start"])
def test_lateral_quantities_equal_the_simulation(unbalanced, window):
    """contact_force_max is the kernel's max_contact_force_n of the same run (1e-10 relative),
    von_mises_max the largest von Mises stress of run_stresses over the window (1e-9; with
    k_t = 1.4 as well); the smooth versions are upper bounds within tau log(N nodes) (N the
    window's samples); the other quantities are unchanged by computing the lateral ones."""
    case, model, opts, sim = unbalanced
    p = sim.parameters(bit_force=90e3)
    run = sim.run(p, keep_states=True)
    met = run.metrics(window=window)
    win = Window(*window, opts.dt)
    scf = 1.4
    lat = LateralSettings(contact=True, stress=stress_data(model, scf))
    q = _q(quantity_function(sim.system, sim.symbolic, win, 0.1, 100.0, lateral=lat), p)
    vm = run_stresses(run, model, window=window, scf=scf).summary()["max_von_mises_pa"]
    assert met["max_contact_force_n"] > 1e4  # the collars hit the wall: not vacuous
    assert q["contact_force_max"] == pytest.approx(met["max_contact_force_n"], rel=1e-10, abs=0)
    assert q["von_mises_max"] == pytest.approx(vm, rel=1e-9, abs=0)
    n_samples = round((window[1] - window[0]) / opts.dt) + 1
    n_nodes, n_points = sim.system.clearance.size, lat.stress.size
    for name, tau, count in (
        ("contact_force_max", lat.tau_contact, n_nodes),
        ("von_mises_max", lat.tau_stress, n_points),
    ):
        excess = q[f"{name}_smooth"] - q[name]
        assert 0 < excess <= tau * np.log(n_samples * count) + 2.0, name
    # without lateral settings: NaN, and the rest bit for bit the same
    plain = _q(quantity_function(sim.system, sim.symbolic, win, 0.1, 100.0), p)
    for name in QUANTITIES:
        if name in LATERAL_QUANTITIES:
            assert np.isnan(plain[name]), name
        else:
            assert plain[name] == q[name], name


#: central-difference steps of p = (f_c N, U_in m/s, Omega rad/s, dW N) and the agreement
#: required of the forward tangents, relative to the largest |derivative| of the quantity
FD_STEPS = (10.0, 1e-4, 1e-6, 10.0)
FD_TOL = 1e-5


def test_lateral_tangents_match_finite_differences(unbalanced):
    """The forward tangents of the smooth contact force and von Mises stress (window
    [0.5, 1] s) against central differences of the quantity Function along f_c, U_in, Omega
    and dW; the values of both Functions are the same numbers."""
    _, model, opts, sim = unbalanced
    win = Window(0.5, T_END, opts.dt)
    lat = LateralSettings(contact=True, stress=stress_data(model))
    fun = quantity_function(sim.system, sim.symbolic, win, 0.1, 100.0, lateral=lat)
    sen = sensitivity_function(sim.system, sim.symbolic, win, 0.1, 100.0, directions=4, lateral=lat)
    p = np.array(sim.parameters(bit_force=90e3, hook_load_deviation=1e3), float).ravel()
    q, dq = (np.array(x) for x in sen(p, np.eye(N_PARAMETERS)[:, :4]))
    np.testing.assert_array_equal(q.ravel(), np.array(fun(p)).ravel())
    for name in ("contact_force_max_smooth", "von_mises_max_smooth"):
        i = QUANTITIES.index(name)
        scale = np.abs(dq[i]).max()
        assert scale > 0, name
        for j, h in enumerate(FD_STEPS):
            e = np.zeros(N_PARAMETERS)
            e[j] = h
            fd = (_q(fun, p + e)[name] - _q(fun, p - e)[name]) / (2 * h)
            assert abs(fd - dq[i, j]) <= FD_TOL * scale, (name, j, fd, dq[i, j])


def _study_data(**limits) -> dict:
    data = tomllib.loads(STUDY_FILE.read_text(encoding="utf-8"))
    data["case"] = "ritto2009_unbalanced"
    data["simulation"].update(t_end=f"{T_END} s", window_start="0.5 s")
    data["scenarios"].update(rule="gauss", n=2)
    data.setdefault("limits", {}).update(limits)
    return data


def test_study_file_lateral_limits():
    """[limits.contact_force] and [limits.von_mises] parse with units, the von Mises scf and
    the smoothing; the study round-trips; the evaluator computes only what is enabled."""
    study = load_study(
        _study_data(
            contact_force={"enabled": True, "max": "150 kN", "form": "chance", "eps": 0.2},
            von_mises={"enabled": True, "max": "60 ksi", "scf": 1.5, "smoothing": "0.2 MPa"},
        )
    )
    cf, vm = study.limit("contact_force"), study.limit("von_mises")
    assert (cf.enabled, cf.form, cf.max, cf.eps, cf.smoothing, cf.scf) == (
        True,
        "chance",
        150e3,
        0.2,
        CONTACT_FORCE.smoothing,
        None,
    )
    assert vm.max == pytest.approx(60e3 * 6894.757293168361, rel=1e-12)
    assert (vm.form, vm.beta, vm.scf, vm.smoothing) == ("cvar", 0.9, 1.5, 2e5)
    assert load_study(study_to_dict(study)) == study
    lat = study_lateral(study)
    assert lat.contact and lat.stress.scf == 1.5 and lat.tau_stress == 2e5
    # the shipped study has no lateral limit on: nothing lateral is built
    assert study_lateral(load_study(STUDY_FILE)) is None


@pytest.mark.parametrize(
    ("limits", "field", "expected"),
    [
        ({"von_mises": {"scf": 0.8}}, "limits.von_mises.scf", ">= 1"),
        ({"von_mises": {"max": "400 kN"}}, "limits.von_mises.max", "Pa"),
        ({"contact_force": {"form": "expectation"}}, "limits.contact_force.form", "cvar"),
        ({"contact_force": {"max": -5}}, "limits.contact_force.max", "N"),
        ({"contact_force": {"scf": 2.0}}, "limits.contact_force.scf", "unknown"),
        ({"fatigue": {"max": "1e-4"}}, "limits.fatigue.max", "1/s"),
        ({"fatigue": {"scf": 0.5}}, "limits.fatigue.scf", ">= 1"),
        ({"fatigue": {"form": "expectation"}}, "limits.fatigue.form", "cvar"),
    ],
)
def test_study_file_lateral_errors_name_the_field(limits, field, expected):
    with pytest.raises(StudyError) as err:
        load_study(_study_data(**limits))
    msg = str(err.value)
    assert field in msg and expected in msg, msg


@pytest.fixture(scope="module")
def lateral_evaluation():
    """The robust evaluator of the short unbalanced study with both lateral limits on, at its
    start point, with and without derivatives."""
    study = load_study(
        _study_data(contact_force={"enabled": True}, von_mises={"enabled": True, "scf": 1.2})
    )
    ev = ScenarioEvaluator.from_study(study, compiler=None)
    z0 = study.start_point()
    return study, ev, z0, ev.evaluate(z0)


def _pairs(e0) -> dict[str, Formulation]:
    """Each lateral kind with each risk measure of a probabilistic limit (a formulation holds a
    kind once); the chance levels are the limits' weighted means (inside the logistic)."""
    mean = {k: float(e0.weights @ e0.limit(k).value) for k in LATERAL}
    K = e0.weights.size
    out = {}
    for i, (a, b) in enumerate(
        (("expectation", "cvar"), ("cvar", "chance"), ("chance", "expectation"))
    ):
        lims = []
        for kind, form in zip(LATERAL, (a, b), strict=True):
            kw = {"beta": 0.8} if form == "cvar" else {"eps": 0.3} if form == "chance" else {}
            lims.append(
                Limit(kind, True, form, mean[kind] * (1.0 if form == "chance" else 1.2), **kw)
            )
        out[f"pair_{i}"] = Formulation(tuple(lims), 0.0, K)
    return out


def test_lateral_limits_through_the_evaluator(lateral_evaluation):
    """The evaluator's lateral arrays are the quantities; the gradients of the limit values and
    of every pair of a lateral kind and a risk measure's rows w.r.t. z (chain rule through the
    Beta scenarios) against central differences of the derivative-free evaluation (aux
    fixed)."""
    study, ev, z0, e0 = lateral_evaluation
    assert set(LATERAL_QUANTITIES) <= set(e0.values)
    np.testing.assert_array_equal(e0.limit(VON_MISES).exact, e0.values["von_mises_max"])
    np.testing.assert_array_equal(
        e0.limit(CONTACT_FORCE).value, e0.values["contact_force_max_smooth"]
    )
    forms = _pairs(e0)
    pairs = {(t.kind.name, t.measure.name) for f in forms.values() for t in f.terms}
    assert pairs == {
        (k, m.name) for k in LATERAL for m in RISK_MEASURES.values() if not m.deterministic
    }
    assert all(LIMIT_KINDS[k].file.forms == ("cvar", "chance") for k in LATERAL)
    aux = {k: f.aux_start(e0) for k, f in forms.items()}
    for k, f in forms.items():  # interior aux: u_k > 0, so that the CVaR row depends on z
        for t in f.terms:
            if t.aux.stop > t.aux.start:
                g = e0.limit(t.kind).value
                aux[k][t.aux.start] = g.min() - 0.5 * (g.max() - g.min()) - 0.01 * abs(g).max()
                aux[k][t.aux.start + 1 : t.aux.stop] = g - aux[k][t.aux.start]

    def outputs(e, with_grad: bool) -> dict[str, np.ndarray]:
        out = {}
        for kind in (CONTACT_FORCE, VON_MISES):
            arr = e.limit(kind)
            out[kind.name] = arr.gradient if with_grad else arr.value
        for label, form in forms.items():
            if not with_grad:
                # the rows compute gradients too: placeholder zeros (the values do not use them)
                zero = {n: np.zeros((e.weights.size, e.z.size)) for n in e0.gradients}
                e = dataclasses.replace(e, gradients=zero)
            for row in form.rows(e, aux[label]):
                out[f"{label}:{row.name}"] = row.grad_z[None, :] if with_grad else row.value
        return out

    grads = outputs(e0, True)
    for j, h in ((0, 10.0), (1, 1e-4), (2, 1e-6)):
        zp, zm = z0.copy(), z0.copy()
        zp[j] += h
        zm[j] -= h
        op = outputs(ev.evaluate(zp, derivatives=False), False)
        om = outputs(ev.evaluate(zm, derivatives=False), False)
        for name, g in grads.items():
            fd = (np.asarray(op[name]) - np.asarray(om[name])) / (2 * h)
            scale = np.abs(g).max()
            if scale == 0:  # a CVaR row whose weights do not move with z: zero, and its FD too
                assert np.all(fd == 0), (name, j, fd)
                continue
            assert np.max(np.abs(fd - g[:, j])) <= FD_TOL * scale, (name, j, fd, g[:, j])
    assert all(np.abs(grads[k]).max() > 0 for k in LATERAL)


def test_active_limits_in_the_report(lateral_evaluation):
    """A limit whose bound is its constrained measure at z (von Mises CVaR, bound within
    ACTIVE_TOL / 2) is active, a loose one (contact force at 10 times its CVaR) is not; the
    report lists the active ones and states each constraint value."""
    study, ev, z0, e0 = lateral_evaluation
    from drillopt.optim.risk import cvar

    w = e0.weights
    vm = cvar(e0.limit(VON_MISES).value, w, 0.9)
    cf = cvar(e0.limit(CONTACT_FORCE).value, w, 0.9)
    form = Formulation(
        (
            Limit("contact_force", True, "cvar", 10 * cf, beta=0.9),
            Limit("von_mises", True, "cvar", vm * (1 + ACTIVE_TOL / 2), beta=0.9, scf=1.2),
        ),
        0.0,
        w.size,
    )
    rep = form.report(e0)
    assert rep["active_limits"] == ["von_mises"]
    # each limit states the unit of its measure and bound
    assert rep["limits"]["von_mises"]["unit"] == "Pa"
    assert rep["limits"]["contact_force"]["unit"] == "N"
    chance = Formulation((Limit("von_mises", True, "chance", vm, eps=0.1, scf=1.2),), 0.0, w.size)
    assert chance.report(e0)["limits"]["von_mises"]["unit"] == "-"  # a probability
    assert rep["limits"]["von_mises"]["active"] and not rep["limits"]["contact_force"]["active"]
    assert rep["limits"]["von_mises"]["constraint_value"] == pytest.approx(
        1 / (1 + ACTIVE_TOL / 2) - 1, rel=1e-9
    )
    # beyond ACTIVE_TOL below the bound: not active
    loose = Formulation(
        (Limit("von_mises", True, "cvar", vm * (1 + 2 * ACTIVE_TOL), beta=0.9, scf=1.2),),
        0.0,
        w.size,
    )
    assert loose.report(e0)["active_limits"] == []


def test_compare_reports_the_active_limits_of_each_optimum(monkeypatch):
    """compare() puts each optimum's active limits (its report's) beside its setpoint."""
    from types import SimpleNamespace

    import drillopt.optim.run as run

    study = load_study(_study_data(von_mises={"enabled": True}))
    active = {True: ["buckling"], False: ["stick_slip", "von_mises"]}

    def fake_optimize(study, nominal, **kw):
        rep = {"setpoint": {"wob_kn": 80.0, "rpm": 120.0, "flow_gpm": 500.0}}
        rep["active_limits"] = active[nominal]
        res = SimpleNamespace(
            z=study.start_point(), report=rep, status="ok", success=True, iterations=1
        )
        res.wall_time_s = 0.0
        res.to_dict = lambda: {"report": rep}
        return res, SimpleNamespace(crit=None)

    keys = ("expected_rop_m_per_s", "expected_rop_m_per_h", "p_stick_slip", "p_buckling")
    keys += ("hole_cleaning_margin", "pump_margin_pa", "max_top_drive_torque_n_m", "mean_mse_pa")
    monkeypatch.setattr(run, "optimize", fake_optimize)
    monkeypatch.setattr(run, "out_of_sample", lambda *a, **k: dict.fromkeys(keys, 0.0))
    out = run.compare(study, verify=False)
    assert out["nominal"]["active_limits"] == ["buckling"]
    assert out["robust"]["active_limits"] == ["stick_slip", "von_mises"]
