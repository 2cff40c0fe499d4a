"""The symbolic Newmark step of the reduced equations and its rollout, in CasADi.

Newmark's average-acceleration rule (beta = 1/4, gamma = 1/2; docs/model.md section 7) on

    M a + C(z) v + K(z) q = f(q, v, t) + b lambda,   b^T q = Omega t,

with the predictor q~ = q_n + h v_n + h^2 (1/2 - beta) a_n, v~ = v_n + h (1 - gamma) a_n and
q_{n+1} = q~ + beta h^2 a, v_{n+1} = v~ + gamma h a. With S = M + gamma h C + beta h^2 K the
step solves [S, -b; b^T, 0] [a; lambda] = [f - C v~ - K q~; (Omega t_{n+1} - b^T q~) / (beta h^2)];
the inverse of the bordered matrix depends only on the setpoints and is formed once per run
(:func:`setup_function`). The nonlinear force is corrected iteratively (predictor: a = a_n):

- "fixed-point": a <- a_lin + P f(q(a), v(a), a);
- "newton" (default): the contact forces (and the full nonlinear forces f_ke + f_se when they
  are on; f_ke depends on a) by fixed point, and the bit-rock law, the stiff force
  (its axial damping 1 / (a2 Z^2) is at least 1.8e7 N s/m), by a Newton step on the bit's axial
  and rotational speeds y = B v with the exact 2 x 2 Jacobian: the equation y = y_lin + G F(y),
  G = gamma h B P B^T, is solved as if the rest were frozen.

Iterations stop when the change of the modal velocities is below ``tol`` relative to their
largest entry, or at ``max_iter``; skipped iterations cost nothing (CasADi ``Switch``), and the
step returns the iterations it used and whether it converged.

With a controlled top drive (docs/model.md section 11; :mod:`drillopt.dynamics.topdrive`) there
is no constraint: the top drive's inertia J b b^T joins M, the PI torque's linear part
k_p b b^T and k_i b b^T joins C and K, S is inverted without a border, and the saturation's
excess joins the Newton step as a third unknown (the top speed).

Every Function takes the parameters p = (f_c, U_in, Omega, W_0 - w_0, k_p, k_i)
(:data:`drillopt.dynamics.system.PARAMETERS`) as an input, so that later stages can map them
over scenarios and differentiate through the rollout.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from drillopt.dynamics.forces import (
    AXIS_RADIUS,
    CONTACT_SMOOTHING,
    bit_rock,
    contact,
    steady_rop,
)
from drillopt.dynamics.system import N_PARAMETERS, ReducedSystem
from drillopt.dynamics.topdrive import controller_terms, controller_torque, saturate
from drillopt.fe.nonlinear import NonlinearFunctions, nonlinear_functions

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
        p -> (*CONSTANTS, x0): the bordered inverse [P, pc; Pl, sc], damping C and stiffness K
        at the setpoint, PB = P B^T and G = gamma h B P B^T for the bit (B: the bit's rows of
        phi), the constant forces, and the initial state x0 = (q0, v0, a0).
    step : casadi.Function
        (x, t1, p, *CONSTANTS) -> (x1, lambda, iterations, converged).
    forces : casadi.Function
        (q, v, t, p) -> generalized nonlinear force (bit, contact, hook, unbalance).
    nonlinear : NonlinearFunctions or None
        The full nonlinear forces f_ke + f_se and their energies, when they are on.
    """

    setup: ca.Function
    step: ca.Function
    forces: ca.Function
    n: int
    nonlinear: NonlinearFunctions | None = None

    def rollout(self, n_steps: int) -> ca.Function:
        """(x0, t0, p, *CONSTANTS) -> (X, lambda, iterations, converged) for n_steps.

        X holds the states after each step as columns (3 n x n_steps). Built once per
        ``n_steps`` (building a mapaccum of 1000 steps takes about half a second).
        """
        if n_steps in self._rollouts:
            return self._rollouts[n_steps]
        h = self._h
        x0 = ca.MX.sym("x0", 3 * self.n)
        t0 = ca.MX.sym("t0")
        ins = [ca.MX.sym(nm, self.setup.sparsity_out(nm)) for nm in CONSTANTS]
        p = ca.MX.sym("p", self.setup.size_in(0))
        tgrid = t0 + h * ca.DM(np.arange(1, n_steps + 1)).T
        acc = self.step.mapaccum("acc", n_steps)
        X, lam, it, conv = acc(x0, tgrid, p, *ins)
        fun = ca.Function(
            f"rollout_{n_steps}",
            [x0, t0, p, *ins],
            [X, lam, it, conv],
            ["x0", "t0", "p", *CONSTANTS],
            ["X", "top_torque", "iterations", "converged"],
        )
        self._rollouts[n_steps] = fun
        return fun

    _h: float = 0.0
    _rollouts: dict = field(default_factory=dict, repr=False)


def _matrices(rs: ReducedSystem, p):
    """M, C, K at the setpoint and model parameters of p (docs/model.md section 7): the
    Rayleigh coefficients and the stabilizers' stiffness factor from p, on the fixed basis
    (docs/uncertainty.md "Where each input enters")."""
    red = rs.reduced
    f_c, u_in = p[0], p[1]
    # exact zeros (between the independent blocks of the basis) are dropped structurally
    M = _sparse_dm(red.mass)
    K = (
        _sparse_dm(red.stiffness_0)
        + u_in**2 * _sparse_dm(red.stiffness_u2)
        - f_c * _sparse_dm(red.stiffness_fc)
    )
    if red.stiffness_stab is not None:
        # the stabilizers' springs scaled by s: K_0 holds them once, so (s - 1) K_stab is added
        # (exact zeros at the case's s = 1: the same numbers)
        s_stab = rs.model_value(p, "stabilizer_stiffness_factor")
        K = K + (s_stab - 1.0) * _sparse_dm(red.stiffness_stab)
    if rs.options.damping:
        C = (
            rs.model_value(p, "rayleigh_mass") * M
            + rs.model_value(p, "rayleigh_stiffness") * K
            + _sparse_dm(red.fluid_damping_0)
            + u_in * _sparse_dm(red.fluid_damping_u)
            + _sparse_dm(red.rigid_damping)
        )
    else:
        C = ca.DM.zeros(rs.n, rs.n)
    if rs.options.random_matrices:
        # dense structure: a run's own (random) matrices fill every entry
        M, C, K = ca.densify(M), ca.densify(C), ca.densify(K)
    return M, C, K


def _generalized_forces(rs: ReducedSystem, q, v, t, p, unbalance: bool = True):
    """The right-hand side f(q, v, t) of the reduced equations (module docstring), without
    the constraint force (and without the rotating unbalance if ``unbalance`` is False); works
    on SX and MX."""
    opts = rs.options
    rows = rs.rows
    f_c, dw = p[0], p[3]
    f = -_sparse_dm(rows["top_axial"]) * dw  # hook force deviation -(W_0 - w_0), upward
    if opts.bit_rock:
        rop = ca.dot(_sparse_dm(rows["bit_axial"]), v)
        w_bit = ca.dot(_sparse_dm(rows["bit_torsion"]), v)
        f_bit, t_bit = bit_rock(rop, w_bit, *rs.bit_rock_constants(p))
        f += _sparse_dm(rows["bit_axial"]) * (f_bit + f_c) + _sparse_dm(rows["bit_torsion"]) * t_bit
    f += _contact_force(rs, q, v, p)
    if unbalance:
        f += unbalance_force(rs, t, p)
    return f


def _contact_force(rs: ReducedSystem, q, v, p):
    """The contact forces at every node on the basis, the friction mu_ip from p."""
    if not rs.options.contact:
        return ca.DM.zeros(rs.n)
    Pv, Pw, Px = (_sparse_dm(rs.rows[k]) for k in ("v", "w", "torsion"))
    f_y, f_z, t_x, _ = contact(
        ca.mtimes(Pv, q),
        ca.mtimes(Pw, q),
        ca.mtimes(Px, v),
        ca.DM(rs.clearance),
        rs.contact_stiffness,
        rs.model_value(p, "contact_friction"),
        ca.DM(rs.outer_radius),
    )
    return ca.mtimes(Pv.T, f_y) + ca.mtimes(Pw.T, f_z) + ca.mtimes(Px.T, t_x)


def unbalance_force(rs: ReducedSystem, t, p):
    """The mass-unbalance force of the collar eccentricity at time t (modal): the speed Omega
    and the eccentricity e from p, amplitude rho A l e Omega^2 per collar node."""
    if not rs.has_unbalance:
        return ca.DM.zeros(rs.n)
    omega = p[2]
    amp = ca.DM(rs.unbalance_shape) * rs.model_value(p, "eccentricity") * omega**2
    Pv, Pw = _sparse_dm(rs.rows["v"]), _sparse_dm(rs.rows["w"])
    return ca.mtimes(Pv.T, amp * ca.cos(omega * t)) + ca.mtimes(Pw.T, amp * ca.sin(omega * t))


def top_rows(rs: ReducedSystem) -> np.ndarray:
    """The rows of phi the correction's Newton step works on: the bit's axial and torsional
    speeds and, with a controlled top drive, the top's speed (m x n)."""
    rows = rs.rows
    out = [rows["bit_axial"], rows["bit_torsion"]] if rs.options.bit_rock else []
    if rs.top_drive is not None:
        out.append(rows["top_torsion"])
    return np.vstack(out) if out else np.zeros((0, rs.n))


def _perturbation_direction(rs: ReducedSystem) -> np.ndarray:
    """Modal direction of the "steady" start's perturbation and of the initial twist: the first
    torsional mode with the rigid torsional mode subtracted so that the top is unchanged
    (b^T d = 0, the imposed rotation holds from t = 0), scaled to a unit value at the bit."""
    rows = rs.rows
    d = np.zeros(rs.n)
    d[rs.first_torsional] = 1.0
    if rs.rigid_torsional >= 0:
        d[rs.rigid_torsional] = (
            -rows["top_torsion"][rs.first_torsional] / rows["top_torsion"][rs.rigid_torsional]
        )
    return d / float(rows["bit_torsion"] @ d)


def _initial_state(rs: ReducedSystem, p, M, C, K, nl: NonlinearFunctions | None = None):
    """(x0, lambda0): x0 = (q0, v0, a0) for the start of ``rs.options`` (docs/model.md section
    6) and the top torque lambda0 that holds the top's speed at t = 0.

    With the full nonlinear forces ``nl``, a0 includes them; f_ke is affine in the
    accelerations, f = f(q0, v0, 0) + J a0, so a0 solves (M - J) a0 = ... exactly. The "steady"
    start is the steady state of the equations without them (their axial-torsional part at
    rest, the twist's shortening E I_p theta_x'^2 / 2, is about 16 N at the seed's point)."""
    n, rows, opts = rs.n, rs.rows, rs.options
    f_c, omega, dw = p[0], p[2], p[3]
    a1, a2, a3, _, _, e = rs.bit_rock_constants(p)
    q0 = ca.MX.zeros(n)
    v0 = ca.MX.zeros(n)
    b = _sparse_dm(rows["top_torsion"])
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
        # the rotating unbalance is not a static load: left out of the steady state (taken at
        # t = 0, it deflected the string by its full static response, far beyond the wall)
        rhs = _generalized_forces(rs, ca.MX.zeros(n), v0, 0.0, p, unbalance=False)
        rhs = rhs - ca.mtimes(C, v0)
        A = ca.vertcat(
            ca.horzcat(K[keep, keep], -b[keep]), ca.horzcat(b[keep].T, ca.MX.zeros(1, 1))
        )
        sol = ca.solve(A, ca.vertcat(rhs[keep], 0), "qr")
        q_keep = sol[: len(keep)]
        sel = np.zeros((n, len(keep)))
        sel[keep, np.arange(len(keep))] = 1.0
        q0 = ca.mtimes(ca.DM(sel), q_keep)
        if rs.first_torsional >= 0 and opts.steady_perturbation:
            v0 += ca.DM(_perturbation_direction(rs)) * omega * opts.steady_perturbation
    if opts.initial_twist:
        if rs.first_torsional < 0:
            raise ValueError(
                f"initial_twist: got {opts.initial_twist!r}, expected 0: the basis has no "
                "torsional mode to twist"
            )
        q0 = q0 + ca.DM(_perturbation_direction(rs)) * opts.initial_twist
    if opts.initial_deflection > 0:
        dq = np.zeros(n)
        for i, plane in zip(rs.first_lateral, ("v", "w"), strict=False):
            dq[i] = opts.initial_deflection / np.abs(rows[plane][:, i]).max()
        q0 = q0 + ca.DM(dq)
    # a0 from the equations at t = 0 with b^T a0 = 0 (constant Omega)
    f0 = _generalized_forces(rs, q0, v0, 0.0, p)
    M0 = ca.DM(M)
    if nl is not None:
        f0 = f0 + nl.forces(q0, v0, ca.DM.zeros(n))
        M0 = M0 - nl.mass_jacobian(q0)
    A0 = ca.vertcat(ca.horzcat(M0, -b), ca.horzcat(b.T, ca.DM.zeros(1, 1)))
    sol = ca.solve(A0, ca.vertcat(f0 - ca.mtimes(C, v0) - ca.mtimes(K, q0), 0), "qr")
    return ca.vertcat(q0, v0, sol[:n]), sol[n]


def _block_inverse(A: ca.MX) -> ca.MX:
    """Inverse of A block by block along the connected components of its sparsity.

    The blocks of the basis (axial, torsional with the constraint border, lateral per plane) are
    independent, so the inverse keeps their exact zeros and the step skips them.
    """
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csgraph

    spA = A.sparsity()
    n = spA.size1()
    rows, cols = spA.get_triplet()
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    n_comp, labels = csgraph.connected_components(graph, directed=False)
    inv = ca.MX(n, n)
    for c in range(n_comp):
        idx = np.flatnonzero(labels == c)
        E = ca.DM(
            sp.coo_matrix(
                (np.ones(idx.size), (np.arange(idx.size), idx)), shape=(idx.size, n)
            ).toarray()
        )
        E = ca.sparsify(E)
        block = ca.solve(A[idx.tolist(), idx.tolist()], ca.DM.eye(idx.size), "qr")
        inv = inv + ca.mtimes(E.T, ca.mtimes(block, E))
    return inv


#: share of the contact-free bound used (a margin for the round-off of the radius)
FREE_MARGIN = 0.98


@dataclass(frozen=True)
class ContactFreeBound:
    """A test, cheap and conservative, that no node touches the borehole wall.

    At node i, v_i = a_i . q and w_i = b_i . q (a_i, b_i: the node's rows of phi), so by
    Cauchy-Schwarz r_i^2 = v_i^2 + w_i^2 + r_0^2 <= m_i (|q_V|^2 + |q_W|^2) + r_0^2 with
    m_i = max(|a_i|^2, |b_i|^2) and q_V, q_W the modal coordinates that move the two planes.
    When s = |q_V|^2 + |q_W|^2 < FREE_MARGIN s_max, s_max = min_i ((c_i - d)^2 - r_0^2) / m_i,
    every node has r_i < c_i - d, where the contact ramp and so every contact force is exactly
    zero (:func:`drillopt.dynamics.forces.smooth_ramp`): skipping the contact law then gives the
    same bits. The test costs 2 |V u W| operations instead of the contact law at every node.
    """

    columns_v: tuple[int, ...]
    columns_w: tuple[int, ...]
    s_max: float

    def measure(self, q):
        """s = |q_V|^2 + |q_W|^2 of a modal displacement (a column, or n x B columns: 1 x B)."""
        if not (self.columns_v or self.columns_w):
            return ca.DM.zeros(1, q.size2())
        return ca.sum1(q[list(self.columns_v), :] ** 2) + ca.sum1(q[list(self.columns_w), :] ** 2)

    def is_free(self, q):
        """1 when no node of a modal displacement can touch the wall (conservative)."""
        return ca.mmax(self.measure(q)) < FREE_MARGIN * self.s_max


def contact_free_bound(rs: ReducedSystem) -> ContactFreeBound:
    """The contact-free test of ``rs`` (:class:`ContactFreeBound`)."""
    a, b = rs.rows["v"], rs.rows["w"]
    cols_v = tuple(int(i) for i in np.flatnonzero(np.any(a != 0, axis=0)))
    cols_w = tuple(int(i) for i in np.flatnonzero(np.any(b != 0, axis=0)))
    m = np.maximum((a * a).sum(axis=1), (b * b).sum(axis=1))
    room = (np.asarray(rs.clearance, float) - CONTACT_SMOOTHING) ** 2 - AXIS_RADIUS**2
    if np.any((room <= 0) | (np.asarray(rs.clearance) <= CONTACT_SMOOTHING)):
        return ContactFreeBound(cols_v, cols_w, -np.inf)  # a node always in contact
    moving = m > 0
    s_max = float(np.min(room[moving] / m[moving])) if moving.any() else np.inf
    return ContactFreeBound(cols_v, cols_w, s_max)


def correction_body(
    rs: ReducedSystem,
    sp: dict,
    nl: NonlinearFunctions | None,
    with_contact: bool = True,
    freeze: bool = False,
) -> ca.Function:
    """One correction iteration of the step (module docstring), an SX Function of one column.

    Inputs (a_k, f_k, q~, v~, a_lin, P, PB, G, p[, done]) -> (a_new, f_new, err): the iterate of
    the accelerations a_k and of the nonlinear force f_k, the predictors, the linear solution
    a_lin (it holds the state-independent forces), the constants of the bordered inverse
    (sparsities ``sp``) and the parameters. ``with_contact=False`` leaves the contact law out
    (exact where :class:`ContactFreeBound` says no node touches). ``freeze=True`` adds an input
    ``done``: a column with done = 1 keeps its iterate (a_k, f_k, err 0), so that a batch of
    columns iterates in lockstep while each column gets exactly the iterates it would get alone.
    """
    n, opts, rows = rs.n, rs.options, rs.rows
    h = opts.dt
    ctl = rs.top_drive is not None
    newton = opts.method == "newton" and (opts.bit_rock or ctl)
    B = _sparse_dm(top_rows(rs))  # m x n
    a_k, f_k = ca.SX.sym("a", n), ca.SX.sym("f", n)
    q_t, v_t, a_lin = ca.SX.sym("q_t", n), ca.SX.sym("v_t", n), ca.SX.sym("a_lin", n)
    Ps, PBs, Gs = ca.SX.sym("P", sp["P"]), ca.SX.sym("PB", sp["PB"]), ca.SX.sym("G", sp["G"])
    ps = ca.SX.sym("p", N_PARAMETERS)
    tl = ca.SX.sym("tlin") if ctl else None
    q_k = q_t + BETA * h * h * a_k
    v_k = v_t + GAMMA * h * a_k
    f_rest = _contact_force(rs, q_k, v_k, ps) if with_contact else ca.SX.zeros(n)
    if nl is not None:
        # the full nonlinear forces f_ke + f_se at the iterate, by fixed point with the contacts
        # (an input here; the MX wrapper below evaluates the mapped Function)
        f_nl = ca.SX.sym("f_nl", n)
        f_rest = f_rest + f_nl
    a_c = a_lin + ca.mtimes(Ps, f_rest) if (with_contact or nl is not None) else a_lin
    m = B.size1()
    if m:
        y = ca.SX.sym("y", m)
        parts = []
        if opts.bit_rock:
            f_bit, t_bit = bit_rock(y[0], y[1], *rs.bit_rock_constants(ps))
            parts += [f_bit + ps[0], t_bit]
        if ctl:
            # the saturation's excess D(T) = sat(T) - T of the motor torque at the top speed
            # y_top (the linear PI torque is in C and K): b^T a = (y_top - b^T v~) / (gamma h)
            bv = ca.SX.sym("bv")
            kappa = ps[4] * GAMMA * h + ps[5] * BETA * h * h
            t_y = tl - kappa * (y[m - 1] - bv) / (GAMMA * h)
            parts.append(saturate(t_y, rs.top_drive.rated_torque) - t_y)
            F = ca.vertcat(*parts)
            Fsx = ca.Function("F", [y, ps, tl, bv], [F, ca.jacobian(F, y)])
            bvt = ca.dot(_sparse_dm(rows["top_torsion"]), v_t)

            def Ffun(yy, pp):
                return Fsx(yy, pp, tl, bvt)
        else:
            F = ca.vertcat(*parts)
            Ffun = ca.Function("F", [y, ps], [F, ca.jacobian(F, y)])
        y_k = ca.mtimes(B, v_k)
        if newton:
            # Newton step on y = y_lin + G F(y) with the contact forces frozen
            y_lin = ca.mtimes(B, v_t + GAMMA * h * a_c)
            F_k, dF_k = Ffun(y_k, ps)
            R = y_k - y_lin - ca.mtimes(Gs, F_k)
            J = ca.DM.eye(m) - ca.mtimes(Gs, dF_k)
            if m == 2:
                det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
                dy = ca.vertcat(J[1, 1] * R[0] - J[0, 1] * R[1], J[0, 0] * R[1] - J[1, 0] * R[0])
                dy = dy / det
            elif m == 1:
                dy = R / J
            else:
                dy = ca.solve(J, R)
            F_new, _ = Ffun(y_k - dy, ps)
        else:
            F_new, _ = Ffun(y_k, ps)
        a_new = a_c + ca.mtimes(PBs, F_new)
        f_new = f_rest + ca.mtimes(B.T, F_new)
    else:
        a_new, f_new = a_c, f_rest
    v_new = v_t + GAMMA * h * a_new
    err = ca.norm_inf(GAMMA * h * (a_new - a_k)) / (ca.norm_inf(v_new) + 1e-300)
    ins = [a_k, f_k, q_t, v_t, a_lin, Ps, PBs, Gs, ps]
    if ctl:
        ins.append(tl)
    outs = [a_new, f_new, err]
    if freeze:
        done = ca.SX.sym("done")
        ins.append(done)
        outs = [
            ca.if_else(done, a_k, a_new),
            ca.if_else(done, f_k, f_new),
            ca.if_else(done, 0, err),
        ]
    name = "body" if with_contact else "body_free"
    if nl is None:
        return ca.Function(name, ins, outs)
    body_sx = ca.Function(f"{name}_sx", [*ins, f_nl], outs)
    mx_ins = [ca.MX.sym(f"i{k}", x.sparsity()) for k, x in enumerate(ins)]
    am, qm, vm = mx_ins[0], mx_ins[2], mx_ins[3]
    fm = nl.forces(qm + BETA * h * h * am, vm + GAMMA * h * am, am)
    return ca.Function(name, mx_ins, body_sx(*mx_ins, fm))


def iteration_switch(
    name: str,
    body: ca.Function,
    free: ca.Function | None,
    bound: ContactFreeBound,
    h: float,
    skip_outputs,
) -> ca.Function:
    """One unrolled correction iteration: (stop, *body inputs) -> body outputs.

    With stop nonzero nothing is computed (``skip_outputs(inputs)``: the iterate unchanged), so
    the iterations after convergence cost only this test; otherwise the contact-free body
    ``free`` when :class:`ContactFreeBound` says no node can touch at q = q~ + beta h^2 a_k
    (inputs 2 and 0), else ``body``.
    """
    ins = [ca.MX.sym(f"i{k}", body.sparsity_in(k)) for k in range(body.n_in())]
    if free is None:
        advance = body
    else:
        choose = ca.Function.if_else(f"{name}_choose", free, body)
        qk = ins[2] + BETA * h * h * ins[0]
        advance = ca.Function(f"{name}_advance", ins, choose(bound.is_free(qk), *ins))
    skip = ca.Function(f"{name}_skip", ins, skip_outputs(ins))
    return ca.Function.if_else(name, skip, advance)


#: Names of the per-run constants computed by the setup Function, in order.
CONSTANTS = ("P", "pc", "Pl", "sc", "C", "K", "PB", "G", "f_const")


def build_functions(rs: ReducedSystem) -> SymbolicSystem:
    """Build the setup, step and force Functions of a reduced system."""
    n, opts, rows = rs.n, rs.options, rs.rows
    h = opts.dt
    B = _sparse_dm(top_rows(rs))  # m x n: the rows of the correction's Newton step
    b = _sparse_dm(rows["top_torsion"])
    ctl = rs.top_drive is not None

    # -- setup: per-run constants (MX) -----------------------------------------------------------
    p = ca.MX.sym("p", N_PARAMETERS)
    M, C, K = _matrices(rs, p)
    f_const = -_sparse_dm(rows["top_axial"]) * p[3]  # hook force deviation -(W_0 - w_0), upward
    nl = nonlinear_functions(rs.nonlinear) if rs.nonlinear is not None else None
    x0, lam0 = _initial_state(rs, p, M, C, K, nl)
    if ctl:
        # the controlled top drive (docs/model.md section 11): J on the top's rotation, the PI
        # torque's linear part in C and K, the integrator preset to lambda0 (the torque that
        # holds the top speed at t = 0: the start is the ideal one's); no constraint
        bb = ca.mtimes(b, b.T)
        M = M + rs.top_drive.inertia * bb
        C = C + p[4] * bb
        K = K + p[5] * bb
        S = M + GAMMA * h * C + BETA * h * h * K
        P = _block_inverse(S)
        f_const = ca.vertcat(f_const + b * lam0, lam0)  # the forces, then the preset torque
        border = [ca.MX.zeros(n, 1), ca.MX.zeros(1, n), ca.MX.zeros(1, 1)]
    else:
        S = M + GAMMA * h * C + BETA * h * h * K
        A = ca.vertcat(ca.horzcat(S, -b), ca.horzcat(b.T, ca.DM.zeros(1, 1)))
        Ainv = _block_inverse(A)
        P = Ainv[:n, :n]
        border = [Ainv[:n, n], Ainv[n, :n], Ainv[n, n]]
    PB = ca.mtimes(P, B.T)
    G = GAMMA * h * ca.mtimes(B, PB)
    consts = [P, *border, C, K, PB, G, f_const]
    setup = ca.Function("setup", [p], [*consts, x0], ["p"], [*CONSTANTS, "x0"])
    sp = {nm: setup.sparsity_out(i) for i, nm in enumerate(CONSTANTS)}

    # -- generalized forces (SX), for reports and tests ---------------------------------------
    qs, vs, ts = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("t")
    ps = ca.SX.sym("p", N_PARAMETERS)
    forces = ca.Function(
        "forces",
        [qs, vs, ts, ps],
        [_generalized_forces(rs, qs, vs, ts, ps)],
        ["q", "v", "t", "p"],
        ["f"],
    )

    # -- one correction iteration (SX); the contact law skipped where no node can touch ---------
    body = correction_body(rs, sp, nl, with_contact=True)
    free = correction_body(rs, sp, nl, with_contact=False) if rs.options.contact else None
    bound = contact_free_bound(rs)
    iterate = iteration_switch("iterate", body, free, bound, h, lambda i: [i[0], i[1], 0])

    # -- the step (MX) ------------------------------------------------------------------------
    x, tm, pm = ca.MX.sym("x", 3 * n), ca.MX.sym("t1"), ca.MX.sym("p", N_PARAMETERS)
    cs = {nm: ca.MX.sym(nm, sp[nm]) for nm in CONSTANTS}
    q, v, a = x[:n], x[n : 2 * n], x[2 * n :]
    qt = q + h * v + h * h * (0.5 - BETA) * a
    vt = v + h * (1 - GAMMA) * a
    forces_const = cs["f_const"][:n] if ctl else cs["f_const"]
    extra = []
    if ctl:
        g_ctl, tlin = controller_terms(rows["top_torsion"], qt, vt, tm, pm, cs["f_const"][n])
        forces_const = forces_const + g_ctl
        extra = [tlin]
    # constant Omega: the constraint is imposed on the acceleration, b^T a = 0, which keeps
    # b^T q = Omega t and b^T v = Omega (x0 satisfies all three); imposed on the angle instead,
    # the multiplier would carry an undamped step-to-step alternation fed by the round-off of
    # b^T q (it grows with Omega t)
    r_c = 0.0
    g = forces_const + unbalance_force(rs, tm, pm) - ca.mtimes(cs["C"], vt) - ca.mtimes(cs["K"], qt)
    al = ca.mtimes(cs["P"], g) + cs["pc"] * r_c
    ll = ca.mtimes(cs["Pl"], g) + cs["sc"] * r_c
    ak, fk = a, ca.MX.zeros(n)
    done, iters = ca.MX(0), ca.MX(0)
    for _ in range(opts.max_iter):
        iters = iters + (1 - done)
        ak, fk, err = iterate(done, ak, fk, qt, vt, al, cs["P"], cs["PB"], cs["G"], pm, *extra)
        done = ca.logic_or(done, err < opts.tol)
    q1 = qt + BETA * h * h * ak
    v1 = vt + GAMMA * h * ak
    if ctl:
        lam = controller_torque(
            rows["top_torsion"], (GAMMA * h, BETA * h * h), rs.top_drive.rated_torque, tlin, ak, pm
        )
    else:
        lam = ll + ca.mtimes(cs["Pl"], fk)
    step = ca.Function(
        "step",
        [x, tm, pm, *cs.values()],
        [ca.vertcat(q1, v1, ak), lam, iters, done],
        ["x", "t1", "p", *CONSTANTS],
        ["x1", "top_torque", "iterations", "converged"],
    )
    out = SymbolicSystem(setup=setup, step=step, forces=forces, n=n, nonlinear=nl)
    out._h = h
    return out
