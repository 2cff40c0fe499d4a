"""The Newmark step with its forward sensitivities, written out (docs/optimization.md).

:func:`tangent_step` maps (x, X_dot) to (x_1, X_dot_1) for D directions of the parameters: the
tangents of the predictor, of the right-hand side (with the tangents of the matrices, which
depend on the setpoint) and of the bordered solve are linear and written directly; the
correction iterations call one SX Function that returns the body's new iterate and its
tangents together (the body and its forward derivative merged by common-subexpression
elimination, so the body's values are computed once per iteration, not twice as when the
step's forward derivative is taken by CasADi around a nominal step). The same iterations as
the values, in the same branches: the exact derivative of the computed rollout, as CasADi's
forward and reverse modes give it (tests/test_optim_gradients.py compares them).
"""

from __future__ import annotations

import casadi as ca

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


def _body_with_tangents(body: ca.Function, D: int) -> ca.Function:
    """(inputs, their D tangents) -> (a_new, f_new, err, a_new tangents, f_new tangents)."""
    fwd = body.forward(D)
    n_in, n_out = body.n_in(), body.n_out()
    ins = [ca.SX.sym(f"i{k}", body.sparsity_in(k)) for k in range(n_in)]
    seeds = [ca.SX.sym(f"d{k}", fwd.sparsity_in(n_in + n_out + k)) for k in range(n_in)]
    outs = body(*ins)
    tang = fwd(*ins, *outs, *seeds)
    exprs = ca.cse([*outs, tang[0], tang[1]])
    return ca.Function(f"{body.name()}_tangent", [*ins, *seeds], exprs)


def _column_blocks(M: ca.MX, cols: int, D: int) -> list[ca.MX]:
    """The D blocks of ``cols`` columns of a tangent laid side by side."""
    return [M[:, d * cols : (d + 1) * cols] for d in range(D)]


def tangent_step(rs: ReducedSystem, sym: SymbolicSystem, directions: int) -> ca.Function:
    """(x, X_dot, t1, p, P_dot, *CONSTANTS, *their tangents) -> (x_1, X_dot_1, rop, w, rop_dot,
    w_dot, converged, T_top, T_top_dot, w_top, w_top_dot) of one Newmark step (module
    docstring; the full nonlinear forces and a controlled top drive are not supported here:
    :func:`drillopt.optim.quantities.sensitivity_function` takes CasADi's forward derivative of
    the step for them).

    The tangents of a constant C (rows x cols) are the D blocks of rows x (cols D) side by side,
    as CasADi's forward derivatives lay them out.
    """
    if sym.nonlinear is not None:
        raise ValueError("tangent_step: the full nonlinear forces are not supported")
    if rs.top_drive is not None:
        raise ValueError("tangent_step: a controlled top drive is not supported")
    n, opts, D = rs.n, rs.options, int(directions)
    h = opts.dt
    sp = {nm: sym.setup.sparsity_out(nm) for nm in CONSTANTS}
    body = _body_with_tangents(correction_body(rs, sp, None, with_contact=True), D)
    free = None
    if opts.contact:
        free = _body_with_tangents(correction_body(rs, sp, None, with_contact=False), D)
    n_body = body.n_in() // 2
    bound = contact_free_bound(rs)
    iterate = iteration_switch(
        "iterate_t", body, free, bound, h, lambda i: [i[0], i[1], 0, i[n_body], i[n_body + 1]]
    )

    x, xd = ca.MX.sym("x", 3 * n), ca.MX.sym("x_dot", 3 * n, D)
    t1, p = ca.MX.sym("t1"), ca.MX.sym("p", N_PARAMETERS)
    pd = ca.MX.sym("p_dot", N_PARAMETERS, D)
    cs = {nm: ca.MX.sym(nm, sp[nm]) for nm in CONSTANTS}
    csd = {nm: ca.MX.sym(f"{nm}_dot", ca.repmat(sp[nm], 1, D)) for nm in CONSTANTS}
    q, v, a = x[:n], x[n : 2 * n], x[2 * n :]
    qd, vd, ad = xd[:n, :], xd[n : 2 * n, :], xd[2 * n :, :]
    qt = q + h * v + h * h * (0.5 - BETA) * a
    vt = v + h * (1 - GAMMA) * a
    qtd = qd + h * vd + h * h * (0.5 - BETA) * ad
    vtd = vd + h * (1 - GAMMA) * ad
    if rs.has_unbalance:
        # the unbalance depends on p through Omega and the eccentricity
        pu = ca.MX.sym("p_u", N_PARAMETERS)
        unb_expr = unbalance_force(rs, t1, pu)
        unb = ca.Function("unbalance", [t1, pu], [unb_expr, ca.jacobian(unb_expr, pu)])
        u, du = unb(t1, p)
    else:
        u, du = ca.MX.zeros(n), ca.MX.zeros(n, N_PARAMETERS)
    g = cs["f_const"] + u - ca.mtimes(cs["C"], vt) - ca.mtimes(cs["K"], qt)
    Cd, Kd = _column_blocks(csd["C"], n, D), _column_blocks(csd["K"], n, D)
    gd = (
        csd["f_const"]
        + ca.mtimes(du, pd)
        - ca.horzcat(*(ca.mtimes(Cd[d], vt) for d in range(D)))
        - ca.mtimes(cs["C"], vtd)
        - ca.horzcat(*(ca.mtimes(Kd[d], qt) for d in range(D)))
        - ca.mtimes(cs["K"], qtd)
    )
    Pd = _column_blocks(csd["P"], n, D)
    al = ca.mtimes(cs["P"], g)
    ald = ca.horzcat(*(ca.mtimes(Pd[d], g) for d in range(D))) + ca.mtimes(cs["P"], gd)
    ak, fk = a, ca.MX.zeros(n)
    akd, fkd = ad, ca.MX.zeros(n, D)
    done = ca.MX(0)
    consts = [cs["P"], cs["PB"], cs["G"], p]
    consts_d = [csd["P"], csd["PB"], csd["G"], pd]
    for _ in range(opts.max_iter):
        ak, fk, err, akd, fkd = iterate(
            done, ak, fk, qt, vt, al, *consts, akd, fkd, qtd, vtd, ald, *consts_d
        )
        done = ca.logic_or(done, err < opts.tol)
    q1, v1 = qt + BETA * h * h * ak, vt + GAMMA * h * ak
    q1d, v1d = qtd + BETA * h * h * akd, vtd + GAMMA * h * akd
    # the top torque, the constraint's multiplier lambda = Pl g + Pl f (newmark's step, the same
    # operations), and its tangents
    lam = ca.mtimes(cs["Pl"], g) + ca.mtimes(cs["Pl"], fk)
    Pld = _column_blocks(csd["Pl"], n, D)
    lamd = ca.horzcat(*(ca.mtimes(Pld[d], g + fk) for d in range(D))) + ca.mtimes(
        cs["Pl"], gd + fkd
    )
    b_ax = ca.DM(rs.rows["bit_axial"]).T
    b_t = ca.DM(rs.rows["bit_torsion"]).T
    b_top = ca.DM(rs.rows["top_torsion"]).T
    return ca.Function(
        "tangent_step",
        [x, xd, t1, p, pd, *cs.values(), *csd.values()],
        [ca.vertcat(q1, v1, ak), ca.vertcat(q1d, v1d, akd), ca.mtimes(b_ax, v1),
         ca.mtimes(b_t, v1), ca.mtimes(b_ax, v1d), ca.mtimes(b_t, v1d), done,
         lam, lamd, ca.mtimes(b_top, v1), ca.mtimes(b_top, v1d)],
    )  # fmt: skip


__all__ = ["tangent_step"]
