"""Per-scenario quantities of the robust optimisation as CasADi functions of p
(docs/optimization.md).

One scenario is one run of the reduced model at p = (f_c, U_in, Omega, dW) (docs/model.md sections
6-8) from the start of the study (``"steady"`` by default) to t_end; over the window
[t_a, t_end] it gives

- ``rop``: time mean of the bit axial speed (trapezoid rule over the window's steps, m/s);
- ``severity``: the stick-slip severity (max w_bit - min w_bit) / (2 Omega), exact;
- ``severity_smooth``: the same with the max and min replaced by log-sum-exp at the
  temperature tau_w (rad/s): smax(w) = m + tau log(sum exp((w_i - m) / tau)), m = max w, and
  smin(w) = -smax(-w). smax lies in [max w, max w + tau log N], so the smooth severity is an
  upper bound of the exact one, above it by at most tau log N / Omega: a setpoint that meets a
  smoothed limit meets the exact one. It is differentiable everywhere;
- ``wob_max``: the largest dynamic weight-on-bit -f_bit over the window (N), exact;
- ``wob_max_smooth``: its log-sum-exp version at the temperature tau_f (N), an upper bound
  (above by at most tau_f log N);
- ``converged``: 1 if every step's correction converged, else 0;
- ``stick_fraction``: share of the window with w_bit < 0.1 Omega (exact, not differentiable);
- ``top_drive_torque_max``: the largest |top-drive torque| over the window's steps (N m; the
  constraint's multiplier of an ideal top drive, the saturated motor torque of a controlled one,
  as the run's ``max_top_drive_torque_n_m``), exact;
- ``top_drive_torque_max_smooth``: log-sum-exp of (T, -T) at the temperature tau_T (N m), an
  upper bound (above by at most tau_T log 2N);
- ``top_drive_power_max`` and ``top_drive_power_max_smooth``: the same for the power T w_top
  (W; w_top the top speed, Omega for an ideal top drive) at the temperature tau_P (W);
- ``mse``: the window's mechanical specific energy (Teale 1965; docs/model.md section 11),
  (<WOB ROP> + <TOB w>) / (A_bit <ROP>) with the trapezoid means, as the run's
  ``mean_mse_pa`` (Pa); differentiable where <ROP> > 0;
- ``contact_force_max`` and ``von_mises_max`` (N, Pa) and their ``_smooth`` versions: the
  largest contact force and von Mises stress over the window (:mod:`drillopt.optim.lateralq`),
  computed only when a :class:`~drillopt.optim.lateralq.LateralSettings` asks for them (NaN
  otherwise).

The top drive's torque and speed are not defined at the initial state (no step): their series
start at step max(first, 1), as the kernel's accumulators do.

:func:`quantity_function` builds the Function p (6) -> q (len(QUANTITIES));
:func:`jacobian_function` its Jacobian dq/dp by CasADi's algorithmic differentiation through the
whole rollout (setup, chunks of the compiled Newmark rollout, the window's reductions); both
are compiled by :class:`drillopt.optim.problem.ScenarioEvaluator`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from drillopt.dynamics.forces import bit_rock
from drillopt.dynamics.kernel import chain
from drillopt.dynamics.newmark import CONSTANTS, SymbolicSystem
from drillopt.dynamics.system import N_PARAMETERS, ReducedSystem
from drillopt.optim.lateralq import LATERAL_QUANTITIES, LateralSettings, with_lateral
from drillopt.optim.lateralq import reduction as lateral_reduction
from drillopt.optim.lateralq import step_function as lateral_step_function
from drillopt.optim.limits import TAU_POWER, TAU_TORQUE
from drillopt.optim.sensitivity import tangent_step

#: outputs of the quantity function, in order
QUANTITIES = (
    "rop",
    "severity",
    "severity_smooth",
    "wob_max",
    "wob_max_smooth",
    "converged",
    "stick_fraction",
    "top_drive_torque_max",
    "top_drive_torque_max_smooth",
    "top_drive_power_max",
    "top_drive_power_max_smooth",
    "mse",
    *LATERAL_QUANTITIES,
)
#: the differentiable ones (the solvers' constraint and objective functions); the lateral ones,
#: computed only when asked, are :data:`drillopt.optim.lateralq.LATERAL_SMOOTH`
SMOOTH = (
    "rop",
    "severity_smooth",
    "wob_max_smooth",
    "top_drive_torque_max_smooth",
    "top_drive_power_max_smooth",
    "mse",
)


@dataclass(frozen=True)
class Window:
    """The window of the quantities: steps ``first`` .. ``n_steps`` (inclusive) of the run."""

    t_start: float
    t_end: float
    dt: float

    @property
    def n_steps(self) -> int:
        return int(round(self.t_end / self.dt))

    @property
    def first(self) -> int:
        return int(round(self.t_start / self.dt))


def _lse_max(x: ca.MX, tau: float) -> ca.MX:
    """m + tau log(sum exp((x - m) / tau)), m = max(x): a smooth upper bound of max(x)."""
    m = ca.mmax(x)
    # m is subtracted and added back: the value is the same for any constant, and the
    # exponentials stay <= 1; the gradient of the result does not depend on m
    return m + tau * ca.log(ca.sum2(ca.exp((x - m) / tau)))


def _check(rs: ReducedSystem, window: Window, temperatures: tuple[float, ...]) -> None:
    if abs(window.dt - rs.options.dt) > 1e-15:
        raise ValueError(f"window.dt: got {window.dt!r}, expected the system's dt {rs.options.dt}")
    if not (0 <= window.first < window.n_steps):
        raise ValueError(
            f"window: got [{window.t_start}, {window.t_end}] s, expected 0 <= t_a < t_end"
        )
    names = ("tau_speed", "tau_force", "tau_torque", "tau_power")
    for nm, tau in zip(names, temperatures, strict=True):
        if not (isinstance(tau, (int, float)) and math.isfinite(tau) and tau > 0):
            raise ValueError(f"{nm}: got {tau!r}, expected a temperature > 0")


def quantity_function(
    rs: ReducedSystem,
    sym: SymbolicSystem,
    window: Window,
    tau_speed: float,
    tau_force: float,
    chunk: int = 1000,
    tau_torque: float = TAU_TORQUE,
    tau_power: float = TAU_POWER,
    lateral: LateralSettings | None = None,
) -> ca.Function:
    """The Function p (6) -> q (len(QUANTITIES)) of one scenario.

    Parameters
    ----------
    rs, sym : ReducedSystem, SymbolicSystem
        The reduced system and its CasADi Functions (its options give dt and the start).
    window : Window
        The window [t_a, t_end] (its dt must be the system's).
    tau_speed, tau_force : float
        Temperatures of the smooth max/min of the bit speed (rad/s) and of the WOB (N).
    chunk : int
        Steps per call of the rollout inside the graph.
    tau_torque, tau_power : float
        Temperatures of the smooth maxima of the top-drive torque (N m) and power (W).
    lateral : LateralSettings, optional
        The lateral quantities to compute (:mod:`drillopt.optim.lateralq`); None: none (NaN).
    """
    n = rs.n
    _check(rs, window, (tau_speed, tau_force, tau_torque, tau_power))
    lat = lateral if lateral is not None and lateral.active else None
    p = ca.MX.sym("p", N_PARAMETERS)
    out = sym.setup(p)
    consts, x = list(out[:-1]), out[-1]
    h = rs.options.dt
    N = window.n_steps
    roll = sym.rollout(chunk)
    b_ax = ca.DM(rs.rows["bit_axial"]).T
    b_t = ca.DM(rs.rows["bit_torsion"]).T
    b_top = ca.DM(rs.rows["top_torsion"]).T
    rops, ws, lams, tops, convs, qs = [], [], [], [], [], []
    done = 0
    # the window's first sample (the state after step `first`; step 0 is x0)
    if window.first == 0:
        rops.append(ca.mtimes(b_ax, x[n : 2 * n]))
        ws.append(ca.mtimes(b_t, x[n : 2 * n]))
        qs.append(x[:n])
    while done < N:
        X, lam, _, conv = roll(x, done * h, p, *consts)
        m = min(chunk, N - done)
        lo = max(0, window.first - done - 1)  # columns j hold step done + 1 + j
        if lo < m:
            V = X[n : 2 * n, lo:m]
            rops.append(ca.mtimes(b_ax, V))
            ws.append(ca.mtimes(b_t, V))
            lams.append(lam[:, lo:m])
            tops.append(ca.mtimes(b_top, V))
            qs.append(X[:n, lo:m])
        convs.append(conv[:, :m])
        x = X[:, m - 1]
        done += m
    rop, w = ca.horzcat(*rops), ca.horzcat(*ws)
    lam, top = ca.horzcat(*lams), ca.horzcat(*tops)
    conv = ca.horzcat(*convs)
    temps = (tau_speed, tau_force, tau_torque, tau_power)
    red = _reduction(rs, rop.numel(), lam.numel(), temps)
    q = red(rop, w, lam, top, ca.mmin(conv), p)
    if lat is None:
        q_lat = ca.DM.nan(len(LATERAL_QUANTITIES), 1)
    else:
        Q = ca.horzcat(*qs)
        ex, sm = lateral_step_function(rs, lat).map(Q.size2())(Q, p)
        q_lat = lateral_reduction(lat, Q.size2())(ex, sm)
    return ca.Function("scenario_quantities", [p], [ca.vertcat(q, q_lat)], ["p"], ["q"])


def _reduction(rs: ReducedSystem, ns: int, nt: int, temperatures: tuple) -> ca.Function:
    """(rop (1 x ns), w (1 x ns), T (1 x nt), w_top (1 x nt), all converged, p) -> q: the
    window's quantities (module docstring) from the bit's axial and rotational speeds at the
    window's ns steps and the top drive's torque and speed at its nt steps (ns, or ns - 1 when
    the window starts at the initial state, which has no torque)."""
    tau_speed, tau_force, tau_torque, tau_power = temperatures
    rop, w = ca.MX.sym("rop", 1, ns), ca.MX.sym("w", 1, ns)
    lam, top = ca.MX.sym("top_drive_torque", 1, nt), ca.MX.sym("top_drive_speed", 1, nt)
    conv, p = ca.MX.sym("converged"), ca.MX.sym("p", N_PARAMETERS)
    wts = np.full(ns, 1.0)
    wts[0] = wts[-1] = 0.5
    wts /= wts.sum()
    wts = ca.DM(wts).T
    f_bit, t_bit = bit_rock(rop, w, *rs.bit_rock_constants(p))
    wob, tob = -f_bit, -t_bit
    omega = p[2]
    power = lam * top
    mean_rop = ca.mtimes(rop, wts.T)
    # Teale's MSE of the window: the energy delivered at the bit per volume drilled
    # (kernel.window_metrics' mean_mse_pa, the same trapezoid weights)
    mse = (ca.mtimes(wob * rop, wts.T) + ca.mtimes(tob * w, wts.T)) / (rs.bit_area * mean_rop)
    q = [
        mean_rop,
        (ca.mmax(w) - ca.mmin(w)) / (2 * omega),
        (_lse_max(w, tau_speed) + _lse_max(-w, tau_speed)) / (2 * omega),
        ca.mmax(wob),
        _lse_max(wob, tau_force),
        conv,
        ca.mtimes(ca.if_else(w < 0.1 * omega, 1.0, 0.0), wts.T),
        ca.mmax(ca.fabs(lam)),
        _lse_max(ca.horzcat(lam, -lam), tau_torque),
        ca.mmax(ca.fabs(power)),
        _lse_max(ca.horzcat(power, -power), tau_power),
        mse,
    ]
    return ca.Function("window_quantities", [rop, w, lam, top, conv, p], [ca.vertcat(*q)])


def sensitivity_function(
    rs: ReducedSystem,
    sym: SymbolicSystem,
    window: Window,
    tau_speed: float,
    tau_force: float,
    directions: int = 3,
    chunk: int = 1000,
    tau_torque: float = TAU_TORQUE,
    tau_power: float = TAU_POWER,
    lateral: LateralSettings | None = None,
) -> ca.Function:
    """(p (6), p_dot (6 x D)) -> (q, dq (len(QUANTITIES) x D)) by forward sensitivities
    (p: :data:`drillopt.dynamics.system.PARAMETERS`).

    The directional derivatives dq = (dq/dp) p_dot along the D columns of p_dot, propagated with
    the state through the Newmark steps: each step maps (x, X_dot) to (x_1, X_dot_1), X_dot the
    3n x D tangents of the state, by the step's forward-mode derivative (CasADi
    ``forward(D)`` of the step, the same iterations as the values: the exact derivative of
    the computed rollout), starting from the tangents of the setup (the initial state and the
    matrices depend on p); the window's reductions are differentiated forward at the end. A
    gradient w.r.t. the 3 decisions costs one augmented rollout, not a reverse sweep through
    every step. Same arguments as :func:`quantity_function`, plus the number of directions.
    The lateral quantities' tangents come from the forward derivative of their per-step
    Function at each step's state and its tangents
    (:func:`drillopt.optim.lateralq.with_lateral`).
    """
    n, D = rs.n, int(directions)
    h = rs.options.dt
    _check(rs, window, (tau_speed, tau_force, tau_torque, tau_power))
    lat = lateral if lateral is not None and lateral.active else None
    b_ax = ca.DM(rs.rows["bit_axial"]).T
    b_t = ca.DM(rs.rows["bit_torsion"]).T
    b_top = ca.DM(rs.rows["top_torsion"]).T
    n_c = len(CONSTANTS)
    if sym.nonlinear is None and rs.top_drive is None:
        aug = tangent_step(rs, sym, D)
    else:
        # the full nonlinear forces or a controlled top drive: CasADi's forward derivative of
        # the step around it
        step, fwd = sym.step, sym.step.forward(D)
        xs, t1, ps = ca.MX.sym("x", 3 * n), ca.MX.sym("t1"), ca.MX.sym("p", N_PARAMETERS)
        cs = [ca.MX.sym(nm, step.sparsity_in(3 + k)) for k, nm in enumerate(CONSTANTS)]
        # the seeds' sparsities: fwd's inputs are (nominal inputs, nominal outputs, seeds)
        n_in, n_out = step.n_in(), step.n_out()
        seed = [ca.MX.sym(f"d{k}", fwd.sparsity_in(n_in + n_out + k)) for k in range(n_in)]
        xd, pd, csd = seed[0], seed[2], seed[3:]
        x1, lam, its, conv = step(xs, t1, ps, *cs)
        sens = fwd(xs, t1, ps, *cs, x1, lam, its, conv, xd, ca.MX.zeros(1, D), pd, *csd)
        v1, v1d = x1[n : 2 * n], sens[0][n : 2 * n, :]
        aug = ca.Function(
            "sensitivity_step",
            [xs, xd, t1, ps, pd, *cs, *csd],
            [x1, sens[0], ca.mtimes(b_ax, v1), ca.mtimes(b_t, v1),
             ca.mtimes(b_ax, v1d), ca.mtimes(b_t, v1d), conv,
             lam, ca.densify(sens[1]), ca.mtimes(b_top, v1), ca.mtimes(b_top, v1d)],
        )  # fmt: skip
    lat_step = None
    if lat is not None:
        lat_step = lateral_step_function(rs, lat)
        aug = with_lateral(aug, lat_step, n, D)
    roll = chain(aug, chunk, 2, "sensitivity")

    p, p_dot = ca.MX.sym("p", N_PARAMETERS), ca.MX.sym("p_dot", N_PARAMETERS, D)
    out = sym.setup(p)
    setup_d = sym.setup.forward(D)(p, *out, p_dot)
    consts, consts_d = list(out[:n_c]), list(setup_d[:n_c])
    x, x_d = out[-1], setup_d[-1]
    N = window.n_steps
    series: dict[str, list] = {k: [] for k in ("rop", "w", "lam", "top")}
    tangents: dict[str, list] = {k: [] for k in series}
    convs = []
    # the lateral maxima per step: exact, smooth, and the smooth ones' tangents (k x D steps)
    lat_ser: dict[str, list] = {"e": [], "s": [], "sd": []}
    if window.first == 0:
        series["rop"].append(ca.mtimes(b_ax, x[n : 2 * n]))
        series["w"].append(ca.mtimes(b_t, x[n : 2 * n]))
        tangents["rop"].append(ca.mtimes(b_ax, x_d[n : 2 * n, :]).T)
        tangents["w"].append(ca.mtimes(b_t, x_d[n : 2 * n, :]).T)
        if lat_step is not None:
            e0, s0 = lat_step(x[:n], p)
            lat_ser["e"].append(e0)
            lat_ser["s"].append(s0)
            lat_ser["sd"].append(lat_step.forward(D)(x[:n], p, e0, s0, x_d[:n, :], p_dot)[1])
    done = 0
    while done < N:
        tgrid = done * h + h * ca.DM(np.arange(1, chunk + 1)).T
        X, Xd, R, W, Rd, Wd, C, L, Ld, T, Td, *LAT = roll(
            x, x_d, tgrid, p, p_dot, *consts, *consts_d
        )
        m = min(chunk, N - done)
        lo = max(0, window.first - done - 1)  # columns j hold step done + 1 + j
        if lo < m:
            for k, val, tan in (("rop", R, Rd), ("w", W, Wd), ("lam", L, Ld), ("top", T, Td)):
                series[k].append(val[:, lo:m])
                # step k's D tangents sit at columns k D .. k D + D - 1: as D x steps
                tangents[k].append(ca.reshape(tan[:, lo * D : m * D], D, m - lo))
            if LAT:
                lat_ser["e"].append(LAT[0][:, lo:m])
                lat_ser["s"].append(LAT[1][:, lo:m])
                lat_ser["sd"].append(LAT[2][:, lo * D : m * D])
        convs.append(C[:, :m])
        x, x_d = X, Xd
        done += m
    vals = {k: ca.horzcat(*v) for k, v in series.items()}
    tans = {k: ca.horzcat(*v) for k, v in tangents.items()}
    conv = ca.mmin(ca.horzcat(*convs))
    ns, nt = vals["rop"].numel(), vals["lam"].numel()
    red = _reduction(rs, ns, nt, (tau_speed, tau_force, tau_torque, tau_power))
    args = [vals["rop"], vals["w"], vals["lam"], vals["top"]]
    q = red(*args, conv, p)
    # seeds of the reduction: direction d's series side by side (1 x len D)
    seeds = [ca.reshape(tans[k].T, 1, a.numel() * D) for k, a in zip(vals, args, strict=True)]
    dq = red.forward(D)(*args, conv, p, q, *seeds, ca.MX.zeros(1, D), p_dot)
    if lat is None:
        # not computed: NaN, with the derivative of a constant (as the reverse-mode Jacobian
        # of quantity_function gives it)
        q_lat = ca.DM.nan(len(LATERAL_QUANTITIES), 1)
        dq_lat = ca.DM.zeros(len(LATERAL_QUANTITIES), D)
    else:
        ex, sm = ca.horzcat(*lat_ser["e"]), ca.horzcat(*lat_ser["s"])
        sd = ca.horzcat(*lat_ser["sd"])  # (k x D ns): step j's D tangents side by side
        lred = lateral_reduction(lat, ex.size2())
        q_lat = lred(ex, sm)
        ns_lat, k = ex.size2(), ex.size1()
        # the seeds of the reduction: direction d's k x ns tangents side by side (k x D ns)
        sd_dirs = ca.horzcat(*(sd[:, d::D] for d in range(D)))
        assert sd_dirs.size2() == ns_lat * D
        dq_lat = lred.forward(D)(ex, sm, q_lat, ca.MX.zeros(k, ns_lat * D), sd_dirs)
    q, dq = ca.vertcat(q, q_lat), ca.vertcat(dq, dq_lat)
    return ca.Function("scenario_sensitivities", [p, p_dot], [q, dq], ["p", "p_dot"], ["q", "dq"])


def jacobian_function(fun: ca.Function) -> ca.Function:
    """p -> (q, dq/dp) of :func:`quantity_function`'s Function, by algorithmic differentiation."""
    p = ca.MX.sym("p", fun.size_in(0))
    q = fun(p)
    return ca.Function(
        "scenario_quantities_jac", [p], [q, ca.jacobian(q, p)], ["p"], ["q", "dq_dp"]
    )


__all__ = [
    "QUANTITIES",
    "SMOOTH",
    "Window",
    "jacobian_function",
    "quantity_function",
    "sensitivity_function",
]
