"""The top drive and the rig (docs/model.md section 11): the controlled top drive against the
ideal one and against the closed-form reflection of torsional waves, the saturation at the
rated torque, the gains' derivatives, the mechanical specific energy, the case tables."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drillopt.dynamics.forces import bit_rock, steady_rop
from drillopt.dynamics.newmark import build_functions
from drillopt.dynamics.simulation import simulate, simulator
from drillopt.dynamics.system import N_PARAMETERS, DynamicsOptions, reduced_system
from drillopt.dynamics.topdrive import SATURATION_KNEE, saturate
from drillopt.io.case import STIFF_FACTOR, Rig, TopDrive
from drillopt.io.casefile import CaseError, case_to_dict, load_case
from drillopt.optim.quantities import (
    QUANTITIES,
    Window,
    jacobian_function,
    quantity_function,
    sensitivity_function,
)
from drillopt.reduced.model import build_model

RPM = np.pi / 30


@pytest.fixture(scope="module")
def seed():
    case = load_case("ritto2009")
    return case, build_model(case)


def _controlled(case, **kw):
    td = TopDrive(model="controlled", **kw)
    return dataclasses.replace(case, top_drive=td)


# -- the ideal top drive as the limit of stiff controllers --------------------------------------
def test_very_high_gains_reproduce_the_ideal_top_drive(seed):
    """A PI controller whose gains grow tends to the imposed rotation: at k_p = 1e6 N m s/rad
    (2300 times the pipe's impedance) the bit speed is within 1 % of the ideal run's over the
    seed's 20 s (measured 8e-4), and ten times the gains bring it ten times closer (the
    controlled top's speed error is of order 1 / k_p).

    The gains are the run's parameters (the tuning only gives their defaults), on the soft top
    drive of the case's rig; its motor torque (at most 11.7 kN m here) stays below the
    saturation's knee, where the saturation is the identity: the runs are those of an unbounded
    motor. On CasADi's virtual machine: a run of these 20 s takes about 1 s there, where
    compiling each of the two kernels takes about 5 s (the compiled kernels give the virtual
    machine's bits: tests/test_dynamics_consistency.py, tests/test_lane_kernel.py)."""
    case, model = seed
    opts = DynamicsOptions(t_end=20.0)
    ideal = simulate(case, opts, model=model, compiler=None)
    ctl = _controlled(case, tuning="soft")
    sim = simulator(ctl, opts, model=model, compiler=None)
    knee = SATURATION_KNEE * sim.system.top_drive.rated_torque
    w = ideal["bit_speed"]
    err = []
    for k_p in (1e5, 1e6):
        res = sim.run(sim.parameters(k_p=k_p, k_i=10 * k_p))
        assert np.nanmax(np.abs(res["top_drive_torque"])) < knee  # no saturation
        err.append(np.abs(res["bit_speed"] - w).max() / np.abs(w).max())
    assert err[1] <= 0.01, err
    assert 8 < err[0] / err[1] < 12, err
    assert ideal.metrics()["stick_slip_severity"] > 0.9  # the comparison sees stick-slip


# -- wave reflection at the controlled top ------------------------------------------------------
ROD_LENGTH, ROD_ELEMENTS, ROD_MODES = 8000.0, 200, 60
J_ROD, KP_ROD, KI_ROD = 50.0, 200.0, 2e3  # kg m^2, N m s/rad, N m/rad
#: steps per call of the rod's rollout
ROD_CHUNK = 300


def _rod(attachment: bool):
    """A uniform 5 in steel pipe, 8 km, no gravity, no bit: torsional waves only."""
    return load_case(
        {
            "name": "rod",
            "gravity": "0 m/s^2",
            "material": {
                "youngs_modulus": "210 GPa",
                "density": "7850 kg/m^3",
                "poisson_ratio": 0.29,
                "shear_factor": 0.8571428571428571,
            },
            "sections": [
                {
                    "length": f"{ROD_LENGTH} m",
                    "outer_diameter": "0.127 m",
                    "inner_diameter": "0.095 m",
                    "elements": ROD_ELEMENTS,
                }
            ],
            "borehole": {"diameter": "0.3 m"},
            "fluid": {
                "density": "1 kg/m^3",
                "inlet_velocity": "0 m/s",
                "drag_coefficient": 0.0,
                "viscous_damping": "0 N*s/m^2",
            },
            "bit_rock": {
                "a1": "3.429e-3 m/s",
                "a2": "5.672e-8 m/(N*s)",
                "a3": "1.374e-4 m/rad",
                "a4": "9.537e6 N*rad",
                "a5": "1.475e3 N*m",
                "regularisation": "2 rad/s",
            },
            "contact": {"stiffness": "1e8 N/m", "friction": 0.0},
            "damping": {
                "rayleigh_mass": "0 1/s",
                "rayleigh_stiffness": "0 s",
                "rigid_axial": "0 N*s/m",
                "rigid_torsional": "0 N*m*s",
            },
            "operating_point": {"rotary_speed": "100 rpm", "bit_force": "0 kN"},
            "hook_load": {"minimum": "0 kN", "maximum": "100 kN"},
            "basis": {
                "axial": 1,
                "torsional": ROD_MODES,
                "lateral": 1,
                "rigid": 2,
                "top_attachment": attachment,
            },
            "top_drive": {
                "model": "controlled",
                "tuning": "custom",
                "inertia": f"{J_ROD} kg*m^2",
                "k_p": f"{KP_ROD} N*m*s",
                "k_i": f"{KI_ROD} N*m",
            },
            "rig": {"rated_torque": "1e12 N*m"},
        }
    )


def _reflection(attachment: bool, freqs_hz) -> tuple[np.ndarray, np.ndarray]:
    """Measured and closed-form energy reflection |W_down / W_up|^2 at the controlled top.

    A Gaussian twist pulse centred at 3 km travels up (theta = f(x + c t), theta' = c f'); at a
    probe 1 km below the top the up- and down-going parts are separated by the characteristics,
    W_up,down = (theta_t +- c theta_x) / 2, and their Fourier transforms over 3 s (the incident
    pulse, the reflected one and its tail; the first wave back from the bit arrives after
    3.7 s) give |r(w)|^2, to be compared with |(Z - zeta) / (Z + zeta)|^2,
    Z(i w) = i w J + k_p + k_i / (i w), zeta = I_p sqrt(G rho).
    """
    case = _rod(attachment)
    model = build_model(case)
    dt, t_end = 2e-3, 3.0
    opts = DynamicsOptions(dt=dt, t_end=t_end, bit_rock=False, contact=False, damping=False)
    rs = reduced_system(case, model.reduced, opts)
    sym = build_functions(rs)
    p = rs.parameter_rows([0.0, 0.0, 0.0, 0.0, KP_ROD, KI_ROD])[0]
    consts = sym.setup(p)[:-1]
    sec = case.sections[0]
    G, rho = sec.material.shear_modulus, sec.material.density
    c, zeta = np.sqrt(G / rho), sec.polar_inertia * np.sqrt(G * rho)
    x = rs.reduced.node_x
    sig = c * 0.08  # 0.08 s wide at the probe
    f = 1e-3 * np.exp(-0.5 * ((x - 3000.0) / sig) ** 2)
    f_x = -(x - 3000.0) / sig**2 * f
    rows = rs.rows["torsion"]
    q0 = np.linalg.lstsq(rows, f, rcond=None)[0]
    v0 = np.linalg.lstsq(rows, c * f_x, rcond=None)[0]
    b = rs.rows["top_torsion"]
    C, K = (np.array(consts[i].full()) for i in (4, 5))
    a0 = np.linalg.solve(rs.reduced.mass + J_ROD * np.outer(b, b), -K @ q0 - C @ v0)
    n_steps = int(round(t_end / dt))
    # chunks of ROD_CHUNK steps, each from the end of the last: the same steps (and bits) as
    # one rollout of n_steps, whose Function takes 10 s to build (0.6 s for ROD_CHUNK steps)
    state, chunks = np.concatenate([q0, v0, a0]), []
    roll = sym.rollout(ROD_CHUNK)
    for k in range(n_steps // ROD_CHUNK):
        chunks.append(np.array(roll(state, k * ROD_CHUNK * dt, p, *consts)[0]))
        state = chunks[-1][:, -1]
    X = np.hstack(chunks)
    assert X.shape[1] == n_steps
    theta = rows @ X[: rs.n]
    i = int(round(1000.0 / (x[1] - x[0])))
    theta_x = (theta[i + 1] - theta[i - 1]) / (x[i + 1] - x[i - 1])
    theta_t = rows[i] @ X[rs.n : 2 * rs.n]
    up, down = (theta_t + c * theta_x) / 2, (theta_t - c * theta_x) / 2
    t = dt * np.arange(1, n_steps + 1)
    w = 2 * np.pi * np.asarray(freqs_hz, float)
    E = np.exp(-1j * np.outer(w, t))
    measured = np.abs(E @ down) ** 2 / np.abs(E @ up) ** 2
    Z = 1j * w * J_ROD + KP_ROD + KI_ROD / (1j * w)
    return measured, np.abs((Z - zeta) / (Z + zeta)) ** 2


def test_reflection_at_the_controlled_top_is_the_closed_form():
    """Within 2 % at 0.5, 1 and 2 Hz with the top-attachment vector in the basis (measured
    0.4 %, 0.4 %, 0.4 %; the closed form there: 0.44, 0.14, 0.44)."""
    freqs = (0.5, 1.0, 2.0)
    measured, exact = _reflection(True, freqs)
    np.testing.assert_allclose(measured, exact, rtol=0.02)
    assert exact.max() / exact.min() > 3  # the three points see different impedances


@pytest.mark.slow
def test_free_interface_modes_alone_miss_the_top_compliance():
    """Without the attachment vector the 60 free-free torsional modes of 8 km leave out the
    string's residual compliance at the top and the reflection is off by 8 % at 2 Hz (why
    ``[basis] top_attachment`` exists; docs/model.md section 11). In the slow tier: it documents
    the basis, the quick tier checks the physics with the attachment."""
    measured, exact = _reflection(False, (2.0,))
    assert measured[0] / exact[0] - 1 > 0.05


# -- the rating ---------------------------------------------------------------------------------
def test_saturation_is_smooth_and_below_the_rating():
    import casadi as ca

    x = ca.SX.sym("x")
    fn = ca.Function("sat", [x], [saturate(x, 10.0), ca.jacobian(saturate(x, 10.0), x)])
    xs = np.linspace(-50, 50, 2001)
    vals = np.array([[float(v) for v in fn(xi)] for xi in xs])
    # at most the rating (tanh rounds to 1 far beyond it), below it near the knee
    assert np.all(np.abs(vals[:, 0]) <= 10.0)
    near = np.abs(xs) < 20.0
    assert np.all(np.abs(vals[near, 0]) < 10.0)
    inside = np.abs(xs) <= SATURATION_KNEE * 10.0
    assert np.array_equal(vals[inside, 0], xs[inside])  # the identity below the knee
    # non-decreasing (strictly near the knee), slope 1 at the knee from both sides: C1
    assert np.all(vals[:, 1] >= 0) and np.all(vals[near, 1] > 0) and np.all(vals[:, 1] <= 1.0)


def test_motor_torque_never_exceeds_the_rating(seed):
    """The soft top drive at the seed point peaks at 9.3 kN m; rated at 8.5 kN m the motor
    torque saturates (reaches above the knee) and never exceeds the rating. On CasADi's
    virtual machine: the rating is a constant of the kernel, whose compiled code (9 s to
    compile for this one run) gives the virtual machine's bits (tests/test_lane_kernel.py)."""
    case, model = seed
    rated = 8.5e3
    ctl = dataclasses.replace(_controlled(case, tuning="soft"), rig=Rig(rated_torque=rated))
    res = simulate(ctl, DynamicsOptions(t_end=20.0), model=model, compiler=None)
    torque = res["top_drive_torque"][1:]
    assert np.nanmax(np.abs(torque)) <= rated
    assert np.nanmax(np.abs(torque)) > SATURATION_KNEE * rated
    power = res["top_drive_power"][1:]
    np.testing.assert_allclose(power, torque * res["top_drive_speed"][1:], rtol=1e-15)


# -- derivatives w.r.t. the gains ---------------------------------------------------------------
def test_gain_derivatives_match_finite_differences(seed):
    """The forward sensitivities of the window's quantities along k_p and k_i (CasADi's forward
    derivative of the step: the gains are Function inputs) against the reverse-mode Jacobian
    (round-off) and central differences (steps 1e-3 of the gains, relative error 1e-5 of each
    row's largest entry) on 1 s of the soft top drive at the seed point."""
    case, model = seed
    ctl = _controlled(case, tuning="soft")
    opts = DynamicsOptions(t_end=1.0, start="steady")
    sim = simulator(ctl, opts, model=model, compile_rollout=False)
    win = Window(0.5, 1.0, opts.dt)
    fun = quantity_function(sim.system, sim.symbolic, win, 0.05, 500.0, chunk=100)
    sens = sensitivity_function(sim.system, sim.symbolic, win, 0.05, 500.0, 2, chunk=100)
    p = sim.parameters()
    seeds = np.zeros((N_PARAMETERS, 2))
    seeds[4, 0] = seeds[5, 1] = 1.0
    _, dq = (np.array(v) for v in sens(p, seeds))
    _, J = (np.array(v) for v in jacobian_function(fun)(p))
    rows = [QUANTITIES.index(s) for s in ("rop", "severity_smooth", "wob_max_smooth")]
    for i in rows:
        scale = np.abs(dq[i]).max()
        assert scale > 0
        assert np.abs(dq[i] - J[i, 4:6]).max() <= 1e-12 * scale
        for j, k in enumerate((4, 5)):
            h = 1e-3 * p[k]
            e = np.zeros(N_PARAMETERS)
            e[k] = h
            fd = (np.array(fun(p + e)) - np.array(fun(p - e))).ravel()[i] / (2 * h)
            assert abs(fd - dq[i, j]) <= 1e-5 * scale, (QUANTITIES[i], k, fd, dq[i, j])


# -- the controller's integral state ------------------------------------------------------------
@pytest.mark.slow  # a kernel of its own (states kept): about 20 s cold
def test_the_integral_state_is_the_top_angle(seed):
    """The trapezoid integral of Omega - (top speed) equals Omega t - (top angle) to round-off
    over 5 s of the stiff top drive: the average-acceleration rule integrates q from v by the
    trapezoid rule, so the integral state needs no state of its own (docs/model.md section 11)."""
    case, model = seed
    res = simulate(
        _controlled(case, tuning="stiff"), DynamicsOptions(t_end=5.0), model=model, keep_states=True
    )
    sim = simulator(
        _controlled(case, tuning="stiff"), DynamicsOptions(), model=model, compile_rollout=False
    )
    b = sim.system.rows["top_torsion"]
    t, omega = res.time, res.attrs["rotary_speed_rad_per_s"]
    speed, angle = res["v"] @ b, res["q"] @ b
    err = omega - speed
    trapezoid = np.concatenate([[0.0], np.cumsum((err[1:] + err[:-1]) / 2 * np.diff(t))])
    np.testing.assert_allclose(trapezoid, omega * t - (angle - angle[0]), rtol=0, atol=1e-9)
    assert np.abs(speed - omega).max() > 0.01 * omega  # the top does move


# -- the mechanical specific energy -------------------------------------------------------------
def test_mse_at_a_steady_point_is_teales(seed):
    """At 60 kN and 180 rpm (no stick-slip) from the exact steady state: the MSE series at t = 0
    is Teale's WOB / A + w TOB / (A ROP) of the steady bit-rock law to 1e-11, and the window's
    energy per volume within 1e-4 of it (the run drifts by 4e-5 from the law's steady ROP).
    On CasADi's virtual machine, as the module's other seed runs (a kernel of its own to
    compile otherwise, about 5 s)."""
    case, model = seed
    f_c, omega = 60e3, 180 * RPM
    opts = DynamicsOptions(t_end=4.0, start="steady", steady_perturbation=0.0)
    res = simulate(case, opts, bit_force=f_c, rotary_speed=omega, model=model, compiler=None)
    br = case.bit_rock
    rop = steady_rop(f_c, omega, br.a1, br.a2, br.a3, br.regularisation)
    f_bit, t_bit = bit_rock(rop, omega, br.a1, br.a2, br.a3, br.a4, br.a5, br.regularisation)
    area = np.pi * case.borehole.diameter**2 / 4
    assert -f_bit == pytest.approx(f_c, rel=1e-12)
    teale = f_c / area + omega * (-t_bit) / (area * rop)
    assert res["mse"][0] == pytest.approx(teale, rel=1e-11)
    m = res.metrics()
    assert m["stick_slip_severity"] < 1e-4
    assert m["mean_mse_pa"] == pytest.approx(teale, rel=1e-4)


# -- the case tables ----------------------------------------------------------------------------
def test_top_drive_and_rig_tables_round_trip(tmp_path):
    from drillopt.io.casefile import save_case

    case = load_case("ritto2009")
    assert case.top_drive == TopDrive() and case.rig == Rig()  # ideal, as in the seed
    assert "top_drive" not in case_to_dict(case) and "rig" not in case_to_dict(case)
    custom = dataclasses.replace(
        case,
        top_drive=TopDrive(model="controlled", tuning="custom", inertia=480.0, k_p=1e4, k_i=3e4),
        rig=Rig(rated_torque=40e3, rated_power=500e3, hook_load_capacity=3000e3),
    )
    path = save_case(custom, tmp_path / "c.toml")
    assert load_case(path) == custom


def test_soft_and_stiff_tunings(seed):
    case, model = seed
    rs = reduced_system(
        _controlled(case, tuning="soft"), model.reduced, DynamicsOptions(top_drive=None)
    )
    td = rs.top_drive
    top = case.sections[0]
    zeta = top.polar_inertia * np.sqrt(top.material.shear_modulus * top.material.density)
    assert td.k_p == pytest.approx(zeta, rel=1e-15)
    assert td.k_i == pytest.approx(td.tuning_frequency**2 * td.inertia, rel=1e-15)
    # the first torsional frequency with the top held: 0.23 Hz on the seed's 10 modes
    assert td.tuning_frequency / (2 * np.pi) == pytest.approx(0.2344, abs=5e-4)
    stiff = reduced_system(case, model.reduced, DynamicsOptions(top_drive="stiff")).top_drive
    assert stiff.k_p == pytest.approx(STIFF_FACTOR * zeta, rel=1e-15)
    assert reduced_system(case, model.reduced, DynamicsOptions(top_drive="ideal")).top_drive is None


@pytest.mark.parametrize(
    "table, message",
    [
        (
            {"model": "controlled", "tuning": "custom", "k_p": "1 kN*m*s"},
            r"top_drive\.k_i: got nothing",
        ),
        (
            {"model": "controlled", "k_p": "1 kN*m*s"},
            r"top_drive\.k_p: got .*only with tuning = 'custom'",
        ),
        ({"model": "remote"}, r"top_drive\.model: got 'remote'"),
        ({"inertia": "-5 kg*m^2"}, r"top_drive\.inertia: got"),
    ],
)
def test_bad_top_drive_tables_name_the_field(table, message):
    data = case_to_dict(load_case("ritto2009"))
    data["top_drive"] = table
    with pytest.raises(CaseError, match=message):
        load_case(data)


def test_gains_need_a_controlled_top_drive(seed):
    case, model = seed
    sim = simulator(case, DynamicsOptions(t_end=1.0), model=model, compile_rollout=False)
    with pytest.raises(ValueError, match="k_p, k_i: got gains for an ideal top drive"):
        sim.parameters(k_p=1e3)
