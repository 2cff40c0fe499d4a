"""The symbolic Newmark step of the reduced equations and its rollout, in CasADi.

Newmark's average-acceleration rule (beta = 1/4, gamma = 1/2; MODEL.md section 7) on

    M a + C(z) v + K(z) q = f(q, v, t) + b lambda,   b^T q = Omega t,

with the predictor q~ = q_n + h v_n + h^2 (1/2 - beta) a_n, v~ = v_n + h (1 - gamma) a_n and
q_{n+1} = q~ + beta h^2 a, v_{n+1} = v~ + gamma h a. With S = M + gamma h C + beta h^2 K the
step solves [S, -b; b^T, 0] [a; lambda] = [f - C v~ - K q~; (Omega t_{n+1} - b^T q~) / (beta h^2)];
the inverse of the bordered matrix depends only on the setpoints and is formed once per run
(:func:`setup_function`). The nonlinear force is corrected iteratively (predictor: a = a_n):

- "fixed-point": a <- a_lin + P f(q(a), v(a));
- "newton" (default): the contact forces by fixed point, and the bit-rock law, the stiff force
  (its axial damping 1 / (a2 Z^2) is at least 1.8e7 N s/m), by a Newton step on the bit's axial
  and rotational speeds y = B v with the exact 2 x 2 Jacobian: the equation y = y_lin + G F(y),
  G = gamma h B P B^T, is solved as if the rest were frozen.

Iterations stop when the change of the modal velocities is below ``tol`` relative to their
largest entry, or at ``max_iter``; skipped iterations cost nothing (CasADi ``Switch``), and the
step returns the iterations it used and whether it converged.

Every Function takes the parameters p = (f_c, U_in, Omega, W_0 - w_0)
(:data:`drillopt.dynamics.system.PARAMETERS`) as an input, so that later stages can map them
over scenarios and differentiate through the rollout.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from drillopt.dynamics.forces import bit_rock, contact, steady_rop
from drillopt.dynamics.system import ReducedSystem

BETA = 0.25
GAMMA = 0.5


def _sparse_dm(a: np.ndarray) -> ca.DM:
    """A constant with its exact zeros dropped, so generated code skips them."""
    return ca.sparsify(ca.DM(np.asarray(a, float)))


@dataclass
class SymbolicSystem:
    """CasADi Functions of one reduced system (built by :func:`build_functions`).

    Attributes
    ----------
    setup : casadi.Function
        p -> (P, pc, Pl, sc, C, K, x0): the bordered inverse, damping and stiffness at the
        setpoint, and the initial state x0 = (q0, v0, a0).
    step : casadi.Function
        (x, t1, p, P, pc, Pl, sc, C, K) -> (x1, lambda, iterations, converged).
    forces : casadi.Function
        (q, v, t, p) -> generalized nonlinear force (bit, contact, hook, unbalance).
    """

    setup: ca.Function
    step: ca.Function
    forces: ca.Function
    n: int

    def rollout(self, n_steps: int) -> ca.Function:
        """(x0, t0, p, P, pc, Pl, sc, C, K) -> (X, lambda, iterations, converged) for n_steps.

        X holds the states after each step as columns (3 n x n_steps).
        """
        h = self._h
        x0 = ca.MX.sym("x0", 3 * self.n)
        t0 = ca.MX.sym("t0")
        ins = [ca.MX.sym(self.setup.name_out(i), self.setup.sparsity_out(i)) for i in range(6)]
        p = ca.MX.sym("p", self.setup.size_in(0))
        tgrid = t0 + h * ca.DM(np.arange(1, n_steps + 1)).T
        acc = self.step.mapaccum("acc", n_steps)
        X, lam, it, conv = acc(x0, tgrid, p, *ins)
        return ca.Function(
            f"rollout_{n_steps}",
            [x0, t0, p, *ins],
            [X, lam, it, conv],
            ["x0", "t0", "p", "P", "pc", "Pl", "sc", "C", "K"],
            ["X", "top_torque", "iterations", "converged"],
        )

    _h: float = 0.0


def _matrices(rs: ReducedSystem, p):
    red = rs.reduced
    f_c, u_in = p[0], p[1]
    M = ca.DM(red.mass)
    K = ca.DM(red.stiffness_0) + u_in**2 * ca.DM(red.stiffness_u2) - f_c * ca.DM(red.stiffness_fc)
    if rs.options.damping:
        C = (
            red.rayleigh_mass * M
            + red.rayleigh_stiffness * K
            + ca.DM(red.fluid_damping_0)
            + u_in * ca.DM(red.fluid_damping_u)
            + ca.DM(red.rigid_damping)
        )
    else:
        C = ca.DM.zeros(rs.n, rs.n)
    return M, C, K


def _generalized_forces(rs: ReducedSystem, q, v, t, p):
    """The right-hand side f(q, v, t) of the reduced equations (module docstring), without
    the constraint force; works on SX and MX."""
    opts = rs.options
    rows = rs.rows
    f_c, omega, dw = p[0], p[2], p[3]
    f = -_sparse_dm(rows["top_axial"]) * dw  # hook force deviation -(W_0 - w_0), upward
    if opts.bit_rock:
        rop = ca.dot(_sparse_dm(rows["bit_axial"]), v)
        w_bit = ca.dot(_sparse_dm(rows["bit_torsion"]), v)
        f_bit, t_bit = bit_rock(rop, w_bit, *rs.bit_rock)
        f += _sparse_dm(rows["bit_axial"]) * (f_bit + f_c) + _sparse_dm(rows["bit_torsion"]) * t_bit
    f += _contact_force(rs, q, v)
    f += _unbalance_force(rs, t, omega)
    return f


def _contact_force(rs: ReducedSystem, q, v):
    if not rs.options.contact:
        return ca.DM.zeros(rs.n)
    Pv, Pw, Px = (_sparse_dm(rs.rows[k]) for k in ("v", "w", "torsion"))
    f_y, f_z, t_x, _ = contact(
        ca.mtimes(Pv, q),
        ca.mtimes(Pw, q),
        ca.mtimes(Px, v),
        ca.DM(rs.clearance),
        rs.contact_stiffness,
        rs.contact_friction,
        ca.DM(rs.outer_radius),
    )
    return ca.mtimes(Pv.T, f_y) + ca.mtimes(Pw.T, f_z) + ca.mtimes(Px.T, t_x)


def _unbalance_force(rs: ReducedSystem, t, omega):
    if not np.any(rs.unbalance):
        return ca.DM.zeros(rs.n)
    amp = ca.DM(rs.unbalance) * omega**2
    Pv, Pw = _sparse_dm(rs.rows["v"]), _sparse_dm(rs.rows["w"])
    return ca.mtimes(Pv.T, amp * ca.cos(omega * t)) + ca.mtimes(Pw.T, amp * ca.sin(omega * t))


def _initial_state(rs: ReducedSystem, p, M, C, K):
    """x0 = (q0, v0, a0) for the start of ``rs.options`` (MODEL.md section 6)."""
    n, rows, opts = rs.n, rs.rows, rs.options
    f_c, omega, dw = p[0], p[2], p[3]
    a1, a2, a3, _, _, e = rs.bit_rock
    q0 = ca.MX.zeros(n)
    v0 = ca.MX.zeros(n)
    b = ca.DM(rows["top_torsion"])
    if rs.rigid_torsional >= 0:
        e_rt = np.zeros(n)
        e_rt[rs.rigid_torsional] = 1.0 / rows["top_torsion"][rs.rigid_torsional]
        v0 += ca.DM(e_rt) * omega
    wob0 = f_c if opts.start == "seed" else f_c - dw
    if rs.rigid_axial >= 0 and opts.bit_rock:
        e_ra = np.zeros(n)
        e_ra[rs.rigid_axial] = 1.0 / rows["bit_axial"][rs.rigid_axial]
        v0 += ca.DM(e_ra) * steady_rop(wob0, omega, a1, a2, a3, e)
    if opts.start == "steady":
        # K q - b lambda = f(0, v0) - C v0, b^T q = 0, with the free axial rigid mode left out
        keep = [i for i in range(n) if i != rs.rigid_axial]
        rhs = _generalized_forces(rs, ca.MX.zeros(n), v0, 0.0, p) - ca.mtimes(C, v0)
        A = ca.vertcat(
            ca.horzcat(K[keep, keep], -b[keep]), ca.horzcat(b[keep].T, ca.MX.zeros(1, 1))
        )
        sol = ca.solve(A, ca.vertcat(rhs[keep], 0), "qr")
        q_keep = sol[: len(keep)]
        sel = np.zeros((n, len(keep)))
        sel[keep, np.arange(len(keep))] = 1.0
        q0 = ca.mtimes(ca.DM(sel), q_keep)
        if rs.first_torsional >= 0 and opts.steady_perturbation:
            e_t = np.zeros(n)
            e_t[rs.first_torsional] = 1.0 / rows["bit_torsion"][rs.first_torsional]
            v0 += ca.DM(e_t) * omega * opts.steady_perturbation
    if opts.initial_deflection > 0:
        dq = np.zeros(n)
        for i, plane in zip(rs.first_lateral, ("v", "w"), strict=False):
            dq[i] = opts.initial_deflection / np.abs(rows[plane][:, i]).max()
        q0 = q0 + ca.DM(dq)
    # a0 from the equations at t = 0 with b^T a0 = 0 (constant Omega)
    f0 = _generalized_forces(rs, q0, v0, 0.0, p)
    A0 = ca.vertcat(ca.horzcat(ca.DM(M), -b), ca.horzcat(b.T, ca.DM.zeros(1, 1)))
    sol = ca.solve(A0, ca.vertcat(f0 - ca.mtimes(C, v0) - ca.mtimes(K, q0), 0), "qr")
    return ca.vertcat(q0, v0, sol[:n])


def build_functions(rs: ReducedSystem) -> SymbolicSystem:
    """Build the setup, step and force Functions of a reduced system."""
    n, opts, rows = rs.n, rs.options, rs.rows
    h = opts.dt
    p = ca.MX.sym("p", 4)
    M, C, K = _matrices(rs, p)
    b = ca.DM(rows["top_torsion"])
    S = M + GAMMA * h * C + BETA * h * h * K
    A = ca.vertcat(ca.horzcat(S, -b), ca.horzcat(b.T, ca.DM.zeros(1, 1)))
    Ainv = ca.solve(A, ca.DM.eye(n + 1), "qr")
    x0 = _initial_state(rs, p, M, C, K)
    setup = ca.Function(
        "setup",
        [p],
        [Ainv[:n, :n], Ainv[:n, n], Ainv[n, :n], Ainv[n, n], C, K, x0],
        ["p"],
        ["P", "pc", "Pl", "sc", "C", "K", "x0"],
    )

    # -- generalized forces (SX) -------------------------------------------------------------
    qs, vs, ts, ps = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("t"), ca.SX.sym("p", 4)
    forces = ca.Function("forces", [qs, vs, ts, ps], [_generalized_forces(rs, qs, vs, ts, ps)],
                         ["q", "v", "t", "p"], ["f"])

    # -- one correction iteration (SX) --------------------------------------------------------
    a_k = ca.SX.sym("a", n)
    q_t, v_t, a_lin = ca.SX.sym("q_t", n), ca.SX.sym("v_t", n), ca.SX.sym("a_lin", n)
    Ps = ca.SX.sym("P", n, n)
    t1 = ca.SX.sym("t1")
    q_k = q_t + BETA * h * h * a_k
    v_k = v_t + GAMMA * h * a_k
    if opts.method == "fixed-point" or not opts.bit_rock:
        f_new = _generalized_forces(rs, q_k, v_k, t1, ps)
        a_new = a_lin + ca.mtimes(Ps, f_new)
    else:
        # everything but the bit-rock law at the current iterate
        f_rest = _generalized_forces_without_bit(rs, q_k, v_k, t1, ps)
        a_c = a_lin + ca.mtimes(Ps, f_rest)
        B = ca.DM(np.vstack([rows["bit_axial"], rows["bit_torsion"]]))  # 2 x n
        y = ca.SX.sym("y", 2)
        f_bit, t_bit = bit_rock(y[0], y[1], *rs.bit_rock)
        F = ca.vertcat(f_bit + ps[0], t_bit)
        dF = ca.jacobian(F, y)
        Ffun = ca.Function("F", [y, ps], [F, dF])
        y_k = ca.mtimes(B, v_k)
        y_lin = ca.mtimes(B, v_t + GAMMA * h * a_c)
        G = GAMMA * h * ca.mtimes(B, ca.mtimes(Ps, B.T))
        F_k, dF_k = Ffun(y_k, ps)
        R = y_k - y_lin - ca.mtimes(G, F_k)
        J = ca.DM.eye(2) - ca.mtimes(G, dF_k)
        det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
        step_y = ca.vertcat(J[1, 1] * R[0] - J[0, 1] * R[1], -J[1, 0] * R[0] + J[0, 0] * R[1]) / det
        y_new = y_k - step_y
        F_new, _ = Ffun(y_new, ps)
        f_new = f_rest + ca.mtimes(B.T, F_new)
        a_new = a_c + ca.mtimes(Ps, ca.mtimes(B.T, F_new))
    v_new = v_t + GAMMA * h * a_new
    err = ca.norm_inf(GAMMA * h * (a_new - a_k)) / (ca.norm_inf(v_new) + 1e-300)
    body_ins = [a_k, q_t, v_t, a_lin, Ps, t1, ps]
    body = ca.Function("body", body_ins, [a_new, f_new, err])
    f_dummy = ca.SX.sym("f", n)
    skip = ca.Function("skip", [a_k, f_dummy, q_t, v_t, a_lin, Ps, t1, ps], [a_k, f_dummy, 0])
    body2 = ca.Function("body2", [a_k, f_dummy, q_t, v_t, a_lin, Ps, t1, ps],
                        body(a_k, q_t, v_t, a_lin, Ps, t1, ps))
    iterate = ca.Function.if_else("iterate", skip, body2)

    # -- the step (MX) ------------------------------------------------------------------------
    x = ca.MX.sym("x", 3 * n)
    tm = ca.MX.sym("t1")
    pm = ca.MX.sym("p", 4)
    P, pc, Pl = ca.MX.sym("P", n, n), ca.MX.sym("pc", n), ca.MX.sym("Pl", 1, n)
    sc, Cm, Km = ca.MX.sym("sc"), ca.MX.sym("C", n, n), ca.MX.sym("K", n, n)
    q, v, a = x[:n], x[n : 2 * n], x[2 * n :]
    qt = q + h * v + h * h * (0.5 - BETA) * a
    vt = v + h * (1 - GAMMA) * a
    r_c = (pm[2] * tm - ca.dot(b, qt)) / (BETA * h * h)
    g = -ca.mtimes(Cm, vt) - ca.mtimes(Km, qt)
    al = ca.mtimes(P, g) + pc * r_c
    ll = ca.mtimes(Pl, g) + sc * r_c
    ak, fk = a, ca.MX.zeros(n)
    done = ca.MX(0)
    iters = ca.MX(0)
    for _ in range(opts.max_iter):
        iters = iters + (1 - done)
        ak, fk, err = iterate(done, ak, fk, qt, vt, al, P, tm, pm)
        done = ca.logic_or(done, err < opts.tol)
    q1 = qt + BETA * h * h * ak
    v1 = vt + GAMMA * h * ak
    lam = ll + ca.mtimes(Pl, fk)
    step = ca.Function(
        "step",
        [x, tm, pm, P, pc, Pl, sc, Cm, Km],
        [ca.vertcat(q1, v1, ak), lam, iters, done],
        ["x", "t1", "p", "P", "pc", "Pl", "sc", "C", "K"],
        ["x1", "top_torque", "iterations", "converged"],
    )
    out = SymbolicSystem(setup=setup, step=step, forces=forces, n=n)
    out._h = h
    return out


def _generalized_forces_without_bit(rs: ReducedSystem, q, v, t, p):
    rows = rs.rows
    f = -_sparse_dm(rows["top_axial"]) * p[3]
    f += _contact_force(rs, q, v)
    f += _unbalance_force(rs, t, p[2])
    return f
