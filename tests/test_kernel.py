"""The lockstep batch kernel (drillopt.dynamics.kernel, engine): the same numbers as the
single-column Newmark rollout of drillopt.dynamics.newmark, whatever the batch; the exact
contact-free skip; the window reductions computed inside the kernel."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from drillopt.dynamics.engine import Engine, check_window
from drillopt.dynamics.forces import AXIS_RADIUS, CONTACT_SMOOTHING, contact, smooth_ramp
from drillopt.dynamics.kernel import (
    ACCUMULATORS,
    batch_kernel,
    initial_accumulators,
    window_steps,
)
from drillopt.dynamics.newmark import CONSTANTS, FREE_MARGIN, contact_free_bound
from drillopt.dynamics.results import series_metrics
from drillopt.dynamics.simulation import simulator
from drillopt.dynamics.system import P_INDEX, DynamicsOptions
from drillopt.io.casefile import load_case
from drillopt.reduced.model import build_model

#: a run with impacts from the first steps (a 3 cm initial deflection) and the collar's unbalance
CONTACT = DynamicsOptions(t_end=0.3, initial_deflection=0.03, eccentricity=5e-3)
SEED = DynamicsOptions(t_end=0.3)
STEPS = 150


@pytest.fixture(scope="module")
def model():
    case = load_case("ritto2009")
    return case, build_model(case)


def _sim(model, opts):
    case, mdl = model
    return simulator(case, opts, model=mdl, compiler=None, chunk=50, compile_rollout=False)


@pytest.mark.parametrize("opts", [SEED, CONTACT], ids=["seed", "contact"])
def test_kernel_state_equals_newmark_rollout_bit_for_bit(model, opts):
    """B = 1: the kernel's states are the single-column rollout's, every bit, over 150 steps
    (with impacts and the unbalance in the contact case)."""
    sim = _sim(model, opts)
    rs, sym = sim.system, sim.symbolic
    p = sim.parameters()
    out = sym.setup(p)
    consts = dict(zip(CONSTANTS, out[:-1], strict=True))
    k = batch_kernel(rs, sym, 1, STEPS, ("state", "iterations"))
    ctl = np.array([0, STEPS, 1.0, 1e12, 0.0])  # the last: the series row stride (the batch)
    alive, acc, *_ = k.start(out[-1], p, ctl, initial_accumulators(1), np.nan, 0, 1, 1, 0)
    res = k.chunk(
        out[-1], acc, alive, 0.0, p, ctl, ca.densify(consts["f_const"]),
        *(consts[nm] for nm in k.shared),
    )  # fmt: skip
    X_kernel = np.array(res[3])
    X_ref, _, its, _ = (np.array(o) for o in sym.rollout(STEPS)(out[-1], 0.0, p, *out[:-1]))
    assert np.array_equal(X_kernel, X_ref)
    assert np.array_equal(np.array(res[4]).ravel(), its.ravel())
    if opts is CONTACT:
        v, w = rs.rows["v"] @ X_ref[: rs.n], rs.rows["w"] @ X_ref[: rs.n]
        assert np.any(np.hypot(v, w) > rs.clearance[:, None])  # the case does touch the wall


@pytest.mark.parametrize("opts", [SEED, CONTACT], ids=["seed", "contact"])
def test_every_column_gets_its_own_bits_whatever_the_batch(model, opts):
    """Columns with different hook-load deviations and rotary speeds (one padded batch of 3 for
    4 columns against batches of one): series, metrics, status identical bit for bit."""
    sim = _sim(model, opts)
    P = np.stack(
        [sim.parameters(rotary_speed=w, hook_load_deviation=d)
         for w, d in ((10.0, -4e3), (12.0, 0.0), (10.5, 3e3), (9.0, 1e3))]
    )  # fmt: skip
    series = ("rop", "bit_speed", "top_drive_torque", "iterations", "lateral_displacement")
    one = Engine(sim.system, sim.symbolic, sim.setup, 1, 50, series, compiler=None)
    three = Engine(sim.system, sim.symbolic, sim.setup, 3, 50, series, compiler=None)
    alone = [one.run(P[k : k + 1]) for k in range(4)]
    batched = [three.run(P[:3]), three.run(P[3:])]
    cols = [(0, 0), (0, 1), (0, 2), (1, 0)]
    for k, (i, j) in enumerate(cols):
        for name in series:
            assert np.array_equal(
                batched[i].series[name][j], alone[k].series[name][0], equal_nan=True
            ), (k, name)
        for name, val in alone[k].metrics.items():
            assert np.array_equal(batched[i].metrics[name][j], val[0], equal_nan=True), name
        assert batched[i].status[j] == alone[k].status[0] == 0


def test_batch_needs_one_bit_force_and_flow(model):
    sim = _sim(model, SEED)
    eng = Engine(sim.system, sim.symbolic, sim.setup, 2, 50, ("rop",), compiler=None)
    P = np.stack([sim.parameters(), sim.parameters(bit_force=50e3)])
    with pytest.raises(ValueError, match="different bit_force, expected one value per batch"):
        eng.run(P)
    P = np.stack([sim.parameters(), sim.parameters()])
    P[1, P_INDEX["rayleigh_mass"]] *= 2
    with pytest.raises(ValueError, match="different rayleigh_mass, expected one value"):
        eng.run(P)
    with pytest.raises(ValueError, match="expected 1 to 2"):
        eng.run(np.repeat(P[:1], 3, axis=0))


def test_window_metrics_equal_series_metrics(model):
    """The kernel's running reductions against series_metrics on the kernel's own series, on a
    window inside the run and on the whole run: 1e-12 relative (the trapezoid sums are
    accumulated step by step in the kernel, by NumPy's dot in series_metrics)."""
    sim = _sim(model, CONTACT)
    series = ("rop", "bit_speed", "force_on_bit", "torque_on_bit", "top_drive_torque",
              "top_drive_power", "iterations", "lateral_displacement", "contact_force")  # fmt: skip
    eng = Engine(sim.system, sim.symbolic, sim.setup, 1, 50, series, compiler=None)
    p = sim.parameters(hook_load_deviation=2e3)
    for window in (None, (0.05, 0.21)):
        run = eng.run(p[None], window=window)
        t = run.steps * CONTACT.dt
        s = {name: run.series[name][0] for name in series}
        ref = series_metrics(t, s, p[2], window, bit_area=sim.system.bit_area)
        for name, val in run.metrics.items():
            if np.isnan(ref[name]):
                assert np.isnan(val[0]), name
            else:
                assert val[0] == pytest.approx(ref[name], rel=1e-12, abs=1e-300), name
        assert ref["max_contact_force_n"] > 1e3  # the window sees impacts


def test_window_steps_and_check():
    assert window_steps(0.0, 1.0, 2e-3) == (0, 500)
    assert window_steps(0.1, 0.4, 2e-3) == (50, 200)
    assert window_steps(0.1001, 0.4, 2e-3) == (51, 200)
    with pytest.raises(ValueError, match="end 3 s, expected at most the run's end"):
        check_window((0.0, 3.0), 2.0)
    with pytest.raises(ValueError, match="0 <= start < end"):
        check_window((1.5, 1.0), 2.0)
    assert check_window(None, 2.0) == (0.0, 2.0)
    assert len(initial_accumulators(3)) == len(ACCUMULATORS)


def test_compact_ramp_is_c1_and_exactly_zero_out_of_contact():
    d = CONTACT_SMOOTHING
    g = np.array([-1.0, -d, -d * (1 - 1e-9), 0.0, d * (1 - 1e-9), d, 1.0])
    r = smooth_ramp(g, d)
    assert r[0] == 0.0 and r[1] == 0.0
    assert r[2] == pytest.approx(0.0, abs=1e-20)
    assert r[3] == pytest.approx(d / 4)
    assert r[4] == pytest.approx(d, rel=1e-8) and r[5] == d and r[6] == 1.0
    # slopes by central differences either side of the joins: 0 and 1
    e = 1e-12
    for x, slope in ((-d, 0.0), (d, 1.0)):
        left = (smooth_ramp(x, d) - smooth_ramp(x - e, d)) / e
        right = (smooth_ramp(x + e, d) - smooth_ramp(x, d)) / e
        assert left == pytest.approx(slope, abs=1e-3) and right == pytest.approx(slope, abs=1e-3)
    assert np.isnan(smooth_ramp(np.nan, d))


def test_contact_free_bound_is_conservative(model):
    """States with s just below the bound's threshold, in random directions of the lateral
    coordinates: every node is farther than d from the wall and every contact force exactly 0;
    the bound is not empty (0 < s_max < inf) and the worst state sampled stays inside."""
    sim = _sim(model, SEED)
    rs = sim.system
    bound = contact_free_bound(rs)
    cols = sorted(set(bound.columns_v) | set(bound.columns_w))
    assert 0 < bound.s_max < np.inf and len(cols) == 10
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(200):
        q = np.zeros(rs.n)
        q[cols] = rng.standard_normal(len(cols))
        q *= np.sqrt(FREE_MARGIN * bound.s_max * (1 - 1e-12) / np.sum(q[cols] ** 2))
        assert float(bound.is_free(ca.DM(q))) == 1.0
        v, w = rs.rows["v"] @ q, rs.rows["w"] @ q
        r = np.sqrt(v * v + w * w + AXIS_RADIUS**2)
        assert np.all(r - rs.clearance <= -CONTACT_SMOOTHING)
        f_y, f_z, t_x, f_n = contact(
            v, w, 3.0, rs.clearance, rs.contact_stiffness, rs.contact_friction, rs.outer_radius
        )
        assert not np.any(f_y) and not np.any(f_z) and not np.any(t_x) and not np.any(f_n)
        worst = max(worst, float(np.max(r / (rs.clearance - CONTACT_SMOOTHING))))
    assert worst < 1.0
