"""The lockstep batch kernel: B realisations advance together through the Newmark step.

One call of the kernel advances B columns (realisations that share the matrices, that is the
bit force f_c and the flow U_in; Omega and the hook-load deviation dW may differ per column)
by ``chunk`` steps of the step of :mod:`drillopt.dynamics.newmark` (docs/model.md section 7):

- the state is a 3n x B block and the linear part of the step is matrix-matrix: the predictor,
  C v~ + K q~ and the bordered inverse applied to all columns at once;
- the correction runs in lockstep: each iteration evaluates the correction body of
  :func:`~drillopt.dynamics.newmark.correction_body` on every column (a loop over the columns in
  the generated C) with ``freeze``: a column that has converged keeps exactly its iterate, so it
  gets the same numbers as alone; the loop stops when the whole batch has converged, and skips
  the contact law when no node of any column can touch the wall
  (:class:`~drillopt.dynamics.newmark.ContactFreeBound`: exact, the contact forces are zeros);
- only what is asked leaves the kernel: per step the series named in ``series``
  (:data:`SCALAR_SERIES`, :data:`NODE_SERIES`, ``"state"``), and per column the running window
  reductions :data:`ACCUMULATORS` (trapezoid sums, extrema, iteration counts) and the failure
  test: a column whose displacements and velocities are not finite or whose sum of |entries|
  exceeds ``DIVERGENCE_LIMIT`` (or, when asked, whose correction did not converge) is stopped
  there: it no longer iterates, its series are NaN from the failing step on, and its reductions
  leave that step out.

Every column's arithmetic is the same whatever B and whichever columns share its batch (sparse
products column by column, the body per column, frozen iterates), so a realisation gives the same
bits alone and in any batch (tests/test_kernel.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from drillopt.dynamics.forces import bit_rock, contact
from drillopt.dynamics.newmark import (
    BETA,
    CONSTANTS,
    GAMMA,
    SymbolicSystem,
    contact_free_bound,
    correction_body,
    iteration_switch,
    unbalance_force,
)
from drillopt.dynamics.system import N_PARAMETERS, ReducedSystem
from drillopt.dynamics.topdrive import controller_terms, controller_torque

#: A column whose sum of |modal displacements and velocities| exceeds this (mass-normalised
#: modal units), or is not finite, has diverged.
DIVERGENCE_LIMIT = 1e12
#: per-step series of one column (name -> unit)
SCALAR_SERIES = {
    "rop": "m/s",
    "bit_speed": "rad/s",
    "force_on_bit": "N",
    "torque_on_bit": "N m",
    "top_drive_torque": "N m",
    "top_drive_speed": "rad/s",
    "top_drive_power": "W",
    "mse": "Pa",
    "iterations": "1",
    "converged": "1",
    "max_lateral_displacement": "m",
    "max_contact_force": "N",
}
#: per-step series at every node (name -> unit)
NODE_SERIES = {"lateral_displacement": "m", "contact_force": "N"}
#: running reductions per column, in order (see :func:`window_metrics`)
ACCUMULATORS = (
    "sum_weights",
    "sum_rop",
    "sum_wob",
    "sum_stick",
    "sum_negative_rop",
    "max_bit_speed",
    "min_bit_speed",
    "max_wob",
    "max_top_drive_torque",
    "max_top_drive_power",
    "sum_thrust_power",
    "sum_rotary_power",
    "max_iterations",
    "sum_iterations",
    "count_iterations",
    "max_lateral_displacement",
    "max_contact_force",
    "first_negative_rop",
    "failure_step",
    "failure_kind",
)
#: the ROP below which the MSE series takes this floor instead (m/s, 0.036 m/h): Teale's
#: rotary term 2 pi N T / (A ROP) is infinite at ROP = 0 (docs/model.md section 11)
MSE_ROP_FLOOR = 1e-5
#: failure kinds in the "failure_kind" accumulator
FAILURE = {0: "ok", 1: "diverged", 2: "not converged"}
_A = {name: i for i, name in enumerate(ACCUMULATORS)}


def initial_accumulators(batch: int) -> np.ndarray:
    """(A, B) start values of :data:`ACCUMULATORS` (zeros, -inf for maxima, +inf for minima)."""
    acc = np.zeros((len(ACCUMULATORS), batch))
    for name in ACCUMULATORS:
        if name.startswith("max_"):
            acc[_A[name]] = -np.inf
        elif name.startswith("min_") or name == "first_negative_rop":
            acc[_A[name]] = np.inf
    acc[_A["failure_step"]] = -1.0
    return acc


def window_steps(t_start: float, t_end: float, dt: float) -> tuple[int, int]:
    """First and last step of the window [t_start, t_end] (steps within 1e-12 s of it count)."""
    first = int(np.ceil((t_start - 1e-12) / dt - 1e-9))
    last = int(np.floor((t_end + 1e-12) / dt + 1e-9))
    return max(first, 0), last


def window_metrics(
    acc: np.ndarray, omega: np.ndarray, dt: float, bit_area: float = float("nan")
) -> dict[str, np.ndarray]:
    """The metrics of :func:`drillopt.dynamics.results.series_metrics` from accumulators (A, b).

    The time means are trapezoid means over the window's steps; a column that failed gets NaN.
    ``mean_mse_pa`` is the mechanical energy delivered at the bit over the window per volume
    drilled, (<WOB ROP> + <TOB w>) / (A_bit <ROP>) (Teale's MSE of the window; NaN if the
    window's mean ROP is not positive).
    """
    a = {name: acc[i] for i, name in enumerate(ACCUMULATORS)}
    ok = a["failure_kind"] == 0
    w = np.where(ok, a["sum_weights"], np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = {
            "stick_slip_severity": (a["max_bit_speed"] - a["min_bit_speed"]) / (2 * omega),
            "stick_time_fraction": a["sum_stick"] / w,
            "mean_rop_m_per_s": a["sum_rop"] / w,
            "mean_wob_n": a["sum_wob"] / w,
            "max_wob_n": a["max_wob"],
            "min_bit_speed_rad_per_s": a["min_bit_speed"],
            "max_bit_speed_rad_per_s": a["max_bit_speed"],
            "negative_rop_fraction": a["sum_negative_rop"] / w,
            "first_negative_rop_s": np.where(
                np.isfinite(a["first_negative_rop"]), a["first_negative_rop"] * dt, np.nan
            ),
            "max_top_drive_torque_n_m": a["max_top_drive_torque"],
            "max_top_drive_power_w": a["max_top_drive_power"],
            "mean_mse_pa": np.where(
                a["sum_rop"] > 0,
                (a["sum_thrust_power"] + a["sum_rotary_power"]) / (bit_area * a["sum_rop"]),
                np.nan,
            ),
            "max_iterations": a["max_iterations"],
            "mean_iterations": np.where(
                a["count_iterations"] > 0, a["sum_iterations"] / a["count_iterations"], 0.0
            ),
            "max_lateral_displacement_m": a["max_lateral_displacement"],
            "max_contact_force_n": a["max_contact_force"],
        }
    out["mean_rop_m_per_h"] = out["mean_rop_m_per_s"] * 3600
    return {k: np.where(ok, v, np.nan) for k, v in out.items()}


def lateral_function(rs: ReducedSystem) -> ca.Function:
    """q (n) -> (lateral displacement and normal contact force at every node, their maxima)."""
    q = ca.SX.sym("q", rs.n)
    v = ca.mtimes(ca.sparsify(ca.DM(rs.rows["v"])), q)
    w = ca.mtimes(ca.sparsify(ca.DM(rs.rows["w"])), q)
    lat = ca.sqrt(v * v + w * w)
    if rs.options.contact:
        *_, f_n = contact(
            v,
            w,
            0.0,
            ca.DM(rs.clearance),
            rs.contact_stiffness,
            rs.contact_friction,
            ca.DM(rs.outer_radius),
        )
    else:
        f_n = ca.SX.zeros(v.shape)
    # dense outputs: a Switch between this and zeros otherwise projects the sparse result into
    # its output, and CasADi 3.8.2's generated code does so even when the caller did not ask for
    # that output (a null pointer: a segmentation fault)
    return ca.Function(
        "lateral", [q], [ca.densify(lat), ca.densify(f_n), ca.mmax(lat), ca.mmax(f_n)]
    )


def observe_function(rs: ReducedSystem) -> ca.Function:
    """The per-column end of a step: failure test, series values and the window reductions.

    (x1, x0, lambda, iterations, converged, alive, t1, p, control, acc, max_lat, max_f_n) ->
    (x kept, alive, acc, rop, bit speed, f_bit, t_bit, lambda, top speed, top power, MSE,
    iterations, converged, max_lat, max_f_n), with control = (first window step, last window
    step, stop on non-convergence, divergence limit).
    """
    n, h = rs.n, rs.options.dt
    x1, x0 = ca.SX.sym("x1", 3 * n), ca.SX.sym("x0", 3 * n)
    lam, its, conv, alive, t1 = (ca.SX.sym(nm) for nm in ("lam", "its", "conv", "alive", "t1"))
    p, ctl = ca.SX.sym("p", N_PARAMETERS), ca.SX.sym("control", 4)
    acc = ca.SX.sym("acc", len(ACCUMULATORS))
    max_lat, max_fn = ca.SX.sym("max_lat"), ca.SX.sym("max_fn")
    j = ca.floor(t1 / h + 0.5)  # the step's index
    # displacements and velocities (the accelerations follow from them); false for NaN, inf
    # (the initial state, step 0, is not a step: it is not tested)
    ok = ca.logic_or(ca.sum1(ca.fabs(x1[: 2 * n])) <= ctl[3], j == 0)
    alive1 = ca.logic_and(alive, ca.logic_and(ok, ca.logic_or(conv, 1 - ctl[2])))
    failed = ca.logic_and(alive, 1 - alive1)
    rop = ca.dot(ca.DM(rs.rows["bit_axial"]), x1[n : 2 * n])
    w = ca.dot(ca.DM(rs.rows["bit_torsion"]), x1[n : 2 * n])
    if rs.options.bit_rock:
        f_bit, t_bit = bit_rock(rop, w, *rs.bit_rock_constants(p))
    else:
        f_bit, t_bit = ca.SX(0), ca.SX(0)
    # the top drive: its speed b^T v (Omega for an ideal one), torque and power
    w_top = ca.dot(ca.DM(rs.rows["top_torsion"]), x1[n : 2 * n])
    power = lam * w_top
    # the mechanical specific energy (Teale 1965) at the bit: WOB / A + w TOB / (A ROP), with
    # WOB = -f_bit, TOB = -t_bit and the ROP floored (MSE_ROP_FLOOR)
    wob, tob = -f_bit, -t_bit
    area = rs.bit_area
    mse = wob / area + w * tob / (area * ca.fmax(rop, MSE_ROP_FLOOR))
    inside = ca.logic_and(alive1, ca.logic_and(j >= ctl[0], j <= ctl[1]))
    end = ca.logic_and(ca.logic_or(j == ctl[0], j == ctl[1]), ctl[0] != ctl[1])
    wt = ca.if_else(inside, ca.if_else(end, 0.5, 1.0), 0.0)
    stepped = ca.logic_and(inside, j > 0)  # the initial state has no step and no iterations

    def upd_max(name, val, cond=inside):
        return ca.if_else(cond, ca.fmax(acc[_A[name]], val), acc[_A[name]])

    new = [acc[i] for i in range(len(ACCUMULATORS))]
    new[_A["sum_weights"]] = acc[_A["sum_weights"]] + wt
    new[_A["sum_rop"]] = acc[_A["sum_rop"]] + wt * rop
    new[_A["sum_wob"]] = acc[_A["sum_wob"]] + wt * (-f_bit)
    new[_A["sum_stick"]] = acc[_A["sum_stick"]] + wt * ca.if_else(w < 0.1 * p[2], 1.0, 0.0)
    new[_A["sum_negative_rop"]] = acc[_A["sum_negative_rop"]] + wt * ca.if_else(rop < 0, 1.0, 0.0)
    new[_A["max_bit_speed"]] = upd_max("max_bit_speed", w)
    new[_A["min_bit_speed"]] = ca.if_else(
        inside, ca.fmin(acc[_A["min_bit_speed"]], w), acc[_A["min_bit_speed"]]
    )
    new[_A["max_wob"]] = upd_max("max_wob", -f_bit)
    new[_A["max_top_drive_torque"]] = upd_max("max_top_drive_torque", ca.fabs(lam), stepped)
    new[_A["max_top_drive_power"]] = upd_max("max_top_drive_power", ca.fabs(power), stepped)
    new[_A["sum_thrust_power"]] = acc[_A["sum_thrust_power"]] + wt * wob * rop
    new[_A["sum_rotary_power"]] = acc[_A["sum_rotary_power"]] + wt * tob * w
    new[_A["max_iterations"]] = upd_max("max_iterations", its)
    new[_A["sum_iterations"]] = acc[_A["sum_iterations"]] + ca.if_else(stepped, its, 0.0)
    new[_A["count_iterations"]] = acc[_A["count_iterations"]] + ca.if_else(stepped, 1.0, 0.0)
    new[_A["max_lateral_displacement"]] = upd_max("max_lateral_displacement", max_lat)
    new[_A["max_contact_force"]] = upd_max("max_contact_force", max_fn)
    neg = ca.logic_and(inside, rop < 0)
    first = acc[_A["first_negative_rop"]]
    new[_A["first_negative_rop"]] = ca.if_else(neg, ca.fmin(first, j), first)
    new[_A["failure_step"]] = ca.if_else(failed, j, acc[_A["failure_step"]])
    new[_A["failure_kind"]] = ca.if_else(failed, ca.if_else(ok, 2.0, 1.0), acc[_A["failure_kind"]])
    nan = ca.SX(np.nan)

    def live(val):
        return ca.if_else(alive1, val, nan)

    outs = [
        x1,  # a stopped column's state is not used again (it does not iterate, its outputs NaN)
        alive1,
        ca.vertcat(*new),
        live(rop),
        live(w),
        live(f_bit),
        live(t_bit),
        live(lam),
        live(w_top),
        live(power),
        live(mse),
        ca.if_else(alive1, its, 0.0),
        ca.if_else(alive1, conv, 0.0),
        live(max_lat),
        live(max_fn),
    ]
    ins = [x1, x0, lam, its, conv, alive, t1, p, ctl, acc, max_lat, max_fn]
    return ca.Function("observe", ins, outs)


#: the observe Function's series outputs, in order (after x, alive, acc)
_OBSERVED = tuple(SCALAR_SERIES)


def _factors(steps: int, largest: int = 16) -> list[int]:
    """steps as a product of factors <= ``largest`` where it can (a larger prime stays whole)."""
    out, rest = [], int(steps)
    while rest > 1:
        f = next((k for k in range(largest, 1, -1) if rest % k == 0), rest)
        out.append(f)
        rest //= f
    return out or [1]


def chain(step: ca.Function, steps: int, n_accum: int, name: str) -> ca.Function:
    """``steps`` calls of ``step`` in sequence, as nested Functions of a few calls each.

    ``step`` maps (*accumulated (n_accum), t, *rest) -> (*accumulated, *outputs): the first
    ``n_accum`` outputs feed the next call's first inputs, input ``n_accum`` is the call's time
    (1 x 1), the other inputs are the same for every call. The result maps
    (*accumulated, t (1 x steps), *rest) -> (*accumulated after the last call, *outputs of every
    call side by side). Like CasADi's ``mapaccum`` (the generated code stays small: a few calls
    per level), but the inputs that do not change are passed, not repeated for every call, and
    only the last accumulated values come out.
    """
    level, size = step, 1
    for times in _factors(steps):
        ins = [ca.MX.sym(f"i{k}", level.sparsity_in(k)) for k in range(level.n_in())]
        t = ca.MX.sym("t", 1, times * size)
        acc, rest = ins[:n_accum], ins[n_accum + 1 :]
        per: list[list[ca.MX]] = [[] for _ in range(level.n_out() - n_accum)]
        for i in range(times):
            out = level(*acc, t[:, i * size : (i + 1) * size], *rest)
            acc = out[:n_accum]
            for lst, val in zip(per, out[n_accum:], strict=True):
                lst.append(val)
        level = ca.Function(
            f"{name}_{times * size}",
            [*ins[:n_accum], t, *rest],
            [*acc, *(ca.horzcat(*lst) for lst in per)],
        )
        size *= times
    return level


@dataclass
class BatchKernel:
    """The kernel Functions of one reduced system for a batch size and a set of series.

    Attributes
    ----------
    start : casadi.Function
        (x0 (3n x B), p (6 x B), control (:data:`N_CONTROL`), acc (A x B)) -> (alive
        (1 x B), acc, *series at step 0): the initial state observed.
    chunk : casadi.Function
        (x (3n x B), acc, alive, t0, p, control, f_const (n x B), *shared constants) ->
        (x, acc, alive, *series): ``steps`` steps; a series of one value per column comes out
        1 x (B steps) (column b of step k at k B + b), a node series nodes x (B steps), the
        state 3n x (B steps).
    series : tuple of str
        The series' names, in the order of the outputs.
    shared : tuple of str
        The names of :data:`~drillopt.dynamics.newmark.CONSTANTS` shared by the batch (all but
        f_const).
    """

    start: ca.Function
    chunk: ca.Function
    batch: int
    steps: int
    series: tuple[str, ...]
    shared: tuple[str, ...]


def batch_kernel(
    rs: ReducedSystem, sym: SymbolicSystem, batch: int, steps: int, series: tuple[str, ...]
) -> BatchKernel:
    """Build the lockstep kernel of ``rs`` for ``batch`` columns and ``steps`` steps per call.

    Parameters
    ----------
    rs, sym : ReducedSystem, SymbolicSystem
        The reduced system and its Functions (:func:`~drillopt.dynamics.newmark.build_functions`).
    batch, steps : int
        Columns per call and steps per call.
    series : tuple of str
        Per-step outputs among :data:`SCALAR_SERIES`, :data:`NODE_SERIES` and ``"state"``.
    """
    known = (*SCALAR_SERIES, *NODE_SERIES, "state")
    bad = [s for s in series if s not in known]
    if bad:
        raise ValueError(f"series: got {bad!r}, expected names among {list(known)}")
    n, opts, B = rs.n, rs.options, int(batch)
    h = opts.dt
    sp = {nm: sym.setup.sparsity_out(nm) for nm in CONSTANTS}
    shared = tuple(nm for nm in CONSTANTS if nm != "f_const")
    nl = sym.nonlinear
    red = [5, 6, 7]  # P, PB, G: shared by the columns
    body = correction_body(rs, sp, nl, with_contact=True, freeze=True).map(
        "body_b", "serial", B, red, []
    )
    free = None
    if opts.contact:
        free = correction_body(rs, sp, nl, with_contact=False, freeze=True)
        free = free.map("body_free_b", "serial", B, red, [])
    bound = contact_free_bound(rs)
    iterate = iteration_switch(
        "iterate_b", body, free, bound, h, lambda i: [i[0], i[1], ca.MX.zeros(1, B)]
    )
    lat_fn = lateral_function(rs)
    n_nodes = lat_fn.size1_out(0)
    lat_b = lat_fn.map("lateral_b", "serial", B, [], [])
    qz = ca.MX.sym("q", n, B)
    lat_zero = ca.Function(
        "lateral_zero",
        [qz],
        [ca.MX.zeros(n_nodes, B), ca.MX.zeros(n_nodes, B), ca.MX.zeros(1, B), ca.MX.zeros(1, B)],
    )
    lateral = ca.Function.if_else("lateral_switch", lat_zero, lat_b)
    observe = observe_function(rs).map("observe_b", "serial", B, [6, 8], [])
    tu, om = ca.MX.sym("t"), ca.MX.sym("p", N_PARAMETERS)
    unb = ca.Function("unbalance", [tu, om], [unbalance_force(rs, tu, om)])
    unb_b = unb.map("unbalance_b", "serial", B, [0], [])

    lat_cols = sorted(set(bound.columns_v) | set(bound.columns_w))

    def observe_state(x1, x0, lam, its, conv, alive, t1, p, ctl, acc):
        q1 = x1[:n, :]
        # every lateral coordinate exactly zero (a straight string): the lateral outputs are
        # exactly zero and their projections are skipped
        zero = ca.mmax(ca.fabs(q1[lat_cols, :])) == 0 if lat_cols else ca.MX(1)
        lat, f_n, max_lat, max_fn = lateral(zero, q1)
        out = observe(x1, x0, lam, its, conv, alive, t1, p, ctl, acc, max_lat, max_fn)
        vals = dict(zip(_OBSERVED, out[3:], strict=True))
        vals["lateral_displacement"], vals["contact_force"] = lat, f_n
        vals["state"] = out[0]
        return out[0], out[1], out[2], [vals[s] for s in series]

    # -- start: the initial state observed ---------------------------------------------------
    # (everything an input: constant inputs of mapped Functions inside a Switch crashed the
    # generated code of CasADi 3.8.2; the host passes lambda NaN, 0 iterations, converged, alive)
    x0s, ps = ca.MX.sym("x0", 3 * n, B), ca.MX.sym("p", N_PARAMETERS, B)
    # control: the observation's four entries (observe_function), then the row stride of the
    # series in the caller's buffers (columns per step; 0: the batch), which only the lane
    # kernel reads (drillopt.dynamics.lanekernel: a batch written into a store of many)
    ctl, acc = ca.MX.sym("control", N_CONTROL), ca.MX.sym("acc", len(ACCUMULATORS), B)
    lam0, its0 = ca.MX.sym("lam", 1, B), ca.MX.sym("its", 1, B)
    conv0, alive00, t00 = ca.MX.sym("conv", 1, B), ca.MX.sym("alive", 1, B), ca.MX.sym("t")
    obs_ctl = ctl[:4]
    _, alive0, acc0, ser0 = observe_state(
        x0s, x0s, lam0, its0, conv0, alive00, t00, ps, obs_ctl, acc
    )
    start = ca.Function(
        f"kernel_start_b{B}",
        [x0s, ps, ctl, acc, lam0, its0, conv0, alive00, t00],
        [alive0, acc0, *ser0],
        ["x0", "p", "control", "acc", "lam", "its", "conv", "alive_in", "t"],
        ["alive", "acc_out", *series],
    )

    # -- one step of the batch --------------------------------------------------------------
    x, t1 = ca.MX.sym("x", 3 * n, B), ca.MX.sym("t1")
    alive = ca.MX.sym("alive", 1, B)
    ctl_on = rs.top_drive is not None
    f_const = ca.MX.sym("f_const", sp["f_const"].size1(), B)
    cs = {nm: ca.MX.sym(nm, sp[nm]) for nm in shared}
    q, v, a = x[:n, :], x[n : 2 * n, :], x[2 * n :, :]
    qt = q + h * v + h * h * (0.5 - BETA) * a
    vt = v + h * (1 - GAMMA) * a
    forces_const = f_const[:n, :] if ctl_on else f_const
    extra = []
    if ctl_on:
        # the controlled top drive (newmark.controller_terms): f_const's last row is the preset
        g_ctl, tlin = controller_terms(rs.rows["top_torsion"], qt, vt, t1, ps, f_const[n, :])
        forces_const = forces_const + g_ctl
        extra = [tlin]
    g = forces_const + unb_b(t1, ps) - ca.mtimes(cs["C"], vt) - ca.mtimes(cs["K"], qt)
    al = ca.mtimes(cs["P"], g)
    ll = ca.mtimes(cs["Pl"], g)
    ak, fk = a, ca.MX.zeros(n, B)
    done = 1 - alive  # a stopped column does not iterate
    iters = ca.MX.zeros(1, B)
    for _ in range(opts.max_iter):
        iters = iters + (1 - done)
        all_done = ca.mmin(done)
        ak, fk, err = iterate(
            all_done, ak, fk, qt, vt, al, cs["P"], cs["PB"], cs["G"], ps, *extra, done
        )
        done = ca.logic_or(done, err < opts.tol)
    q1 = qt + BETA * h * h * ak
    v1 = vt + GAMMA * h * ak
    lam = (
        controller_torque(
            rs.rows["top_torsion"],
            (GAMMA * h, BETA * h * h),
            rs.top_drive.rated_torque,
            tlin,
            ak,
            ps,
        )
        if ctl_on
        else ll + ca.mtimes(cs["Pl"], fk)
    )
    x1 = ca.vertcat(q1, v1, ak)
    conv = ca.logic_and(done, alive)
    xk, alive1, acc1, ser = observe_state(x1, x, lam, iters, conv, alive, t1, ps, obs_ctl, acc)
    step = ca.Function(
        "kernel_step",
        [x, acc, alive, t1, ps, ctl, f_const, *cs.values()],
        [xk, acc1, alive1, *ser],
    )
    # -- a chunk of steps: nested Functions of a few steps each (the code stays small), the
    # time grid computed once as mapaccum does (t0 + h k), only the last state kept
    t0 = ca.MX.sym("t0")
    css = {nm: ca.MX.sym(nm, sp[nm]) for nm in shared}
    level = chain(step, steps, 3, "steps")
    xs, accs = ca.MX.sym("x", 3 * n, B), ca.MX.sym("acc", len(ACCUMULATORS), B)
    alives = ca.MX.sym("alive", 1, B)
    tgrid = t0 + h * ca.DM(np.arange(1, steps + 1)).T
    out = level(xs, accs, alives, tgrid, ps, ctl, f_const, *css.values())
    chunk = ca.Function(
        f"kernel_b{B}_s{steps}",
        [xs, accs, alives, t0, ps, ctl, f_const, *css.values()],
        out,
        ["x", "acc", "alive", "t0", "p", "control", "f_const", *shared],
        ["x_out", "acc_out", "alive_out", *series],
    )
    return BatchKernel(start, chunk, B, int(steps), tuple(series), shared)


#: the entries of the kernel's control input: the first and last window steps, stop on
#: non-convergence, the divergence limit (:func:`observe_function`) and the row stride of the
#: series outputs (columns per step in the caller's buffers, 0 for the batch; read by the lane
#: kernel only, :meth:`drillopt.dynamics.engine.Engine.run`'s ``store``)
N_CONTROL = 5

#: the names of the window metrics (the keys of :func:`window_metrics`), in order
METRIC_NAMES: tuple[str, ...] = tuple(window_metrics(initial_accumulators(1), np.ones(1), 1.0))

__all__ = [
    "ACCUMULATORS",
    "DIVERGENCE_LIMIT",
    "FAILURE",
    "METRIC_NAMES",
    "MSE_ROP_FLOOR",
    "NODE_SERIES",
    "N_CONTROL",
    "SCALAR_SERIES",
    "BatchKernel",
    "batch_kernel",
    "initial_accumulators",
    "lateral_function",
    "observe_function",
    "window_metrics",
    "window_steps",
]
