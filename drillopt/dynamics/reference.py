"""NumPy reference of the Newmark step (same algorithm as :mod:`drillopt.dynamics.newmark`).

A direct, loop-based transcription used by the consistency tests (CasADi against NumPy) and as a
baseline in the benchmarks. It builds its per-run constants with ``numpy.linalg`` (a dense
inverse of the bordered matrix), not with CasADi.
"""

from __future__ import annotations

import numpy as np

from drillopt.dynamics.forces import bit_rock, contact, steady_rop
from drillopt.dynamics.newmark import BETA, GAMMA
from drillopt.dynamics.system import ReducedSystem


class NumpyReference:
    """The reduced system at one parameter vector p = (f_c, U_in, Omega, W_0 - w_0).

    Parameters
    ----------
    rs : ReducedSystem
        The system and its options.
    p : array_like
        Parameters (:data:`drillopt.dynamics.system.PARAMETERS`).
    matrices : (M, C, K), optional
        The run's own reduced matrices (random matrices) instead of the system's at p.
    """

    def __init__(self, rs: ReducedSystem, p, matrices=None) -> None:
        if rs.nonlinear is not None:
            raise ValueError(
                "options.nonlinear: got True, expected False: the NumPy reference integrator "
                "has no f_ke, f_se (they are checked against drillopt.fe.nonlinear_reference)"
            )
        self.rs = rs
        self.p = rs.parameter_rows(np.asarray(p, float))[0]
        red, opts = rs.reduced, rs.options
        f_c, u_in = self.p[0], self.p[1]
        n = rs.n
        self.M = red.mass
        self.K = red.stiffness(f_c, u_in)
        if red.stiffness_stab is not None:
            self.K = self.K + (rs.model_value(self.p, "stabilizer_stiffness_factor") - 1.0) * (
                red.stiffness_stab
            )
        if opts.damping:
            self.C = (
                rs.model_value(self.p, "rayleigh_mass") * self.M
                + rs.model_value(self.p, "rayleigh_stiffness") * self.K
                + red.fluid_damping_0
                + u_in * red.fluid_damping_u
                + red.rigid_damping
            )
        else:
            self.C = np.zeros((n, n))
        if matrices is not None:
            self.M, self.C, self.K = (np.asarray(a, float) for a in matrices)
        h = opts.dt
        self.b = rs.rows["top_torsion"]
        self.B = np.vstack([rs.rows["bit_axial"], rs.rows["bit_torsion"]])
        S = self.M + GAMMA * h * self.C + BETA * h * h * self.K
        A = np.block([[S, -self.b[:, None]], [self.b[None, :], np.zeros((1, 1))]])
        Ainv = np.linalg.inv(A)
        self.P, self.pc, self.Pl, self.sc = Ainv[:n, :n], Ainv[:n, n], Ainv[n, :n], Ainv[n, n]
        self.PB = self.P @ self.B.T
        self.G = GAMMA * h * self.B @ self.PB
        self.f_const = -rs.rows["top_axial"] * self.p[3]

    # -- forces ----------------------------------------------------------------------------
    def bit_forces(self, y: np.ndarray) -> np.ndarray:
        """(f_bit + f_c, t_bit) at bit speeds y = (rop, w_bit)."""
        f_bit, t_bit = bit_rock(y[0], y[1], *self.rs.bit_rock_constants(self.p))
        return np.array([f_bit + self.p[0], t_bit])

    def bit_jacobian(self, y: np.ndarray, eps: float = 1e-7) -> np.ndarray:
        """d(bit_forces)/dy by central differences (the CasADi step uses the exact one)."""
        J = np.empty((2, 2))
        for j in range(2):
            d = np.zeros(2)
            d[j] = eps * max(1.0, abs(y[j]))
            J[:, j] = (self.bit_forces(y + d) - self.bit_forces(y - d)) / (2 * d[j])
        return J

    def contact_force(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        rs = self.rs
        if not rs.options.contact:
            return np.zeros(rs.n)
        Pv, Pw, Px = rs.rows["v"], rs.rows["w"], rs.rows["torsion"]
        f_y, f_z, t_x, _ = contact(
            Pv @ q,
            Pw @ q,
            Px @ v,
            rs.clearance,
            rs.contact_stiffness,
            rs.model_value(self.p, "contact_friction"),
            rs.outer_radius,
        )
        return Pv.T @ f_y + Pw.T @ f_z + Px.T @ t_x

    def unbalance_force(self, t: float) -> np.ndarray:
        rs = self.rs
        if not rs.has_unbalance:
            return np.zeros(rs.n)
        om = self.p[2]
        amp = rs.unbalance_shape * rs.model_value(self.p, "eccentricity") * om**2
        return rs.rows["v"].T @ (amp * np.cos(om * t)) + rs.rows["w"].T @ (amp * np.sin(om * t))

    def forces(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """All generalized nonlinear forces f(q, v, t) (no constraint force)."""
        f = self.f_const + self.contact_force(q, v) + self.unbalance_force(t)
        if self.rs.options.bit_rock:
            f = f + self.B.T @ self.bit_forces(self.B @ v)
        return f

    # -- initial state -----------------------------------------------------------------------
    def _twist_direction(self) -> np.ndarray:
        """First torsional mode, top compensated by the rigid mode, unit value at the bit."""
        rs, rows = self.rs, self.rs.rows
        d = np.zeros(rs.n)
        d[rs.first_torsional] = 1.0
        if rs.rigid_torsional >= 0:
            top = rows["top_torsion"]
            d[rs.rigid_torsional] = -top[rs.first_torsional] / top[rs.rigid_torsional]
        return d / (rows["bit_torsion"] @ d)

    def initial_state(self) -> np.ndarray:
        rs, opts = self.rs, self.rs.options
        n, rows = rs.n, rs.rows
        f_c, omega, dw = self.p[0], self.p[2], self.p[3]
        a1, a2, a3, _, _, e = rs.bit_rock_constants(self.p)
        q0, v0 = np.zeros(n), np.zeros(n)
        if rs.rigid_torsional >= 0:
            v0[rs.rigid_torsional] += omega / rows["top_torsion"][rs.rigid_torsional]
        wob0 = f_c if opts.start == "seed" else f_c - dw
        if rs.rigid_axial >= 0 and opts.bit_rock:
            v0[rs.rigid_axial] += (
                steady_rop(wob0, omega, a1, a2, a3, e) / rows["bit_axial"][rs.rigid_axial]
            )
        if opts.start == "steady":
            keep = [i for i in range(n) if i != rs.rigid_axial]
            rhs = self.forces(np.zeros(n), v0, 0.0) - self.C @ v0
            b = self.b[keep]
            Kk = self.K[np.ix_(keep, keep)]
            A = np.block([[Kk, -b[:, None]], [b[None, :], np.zeros((1, 1))]])
            sol = np.linalg.solve(A, np.concatenate([rhs[keep], [0.0]]))
            q0[keep] = sol[:-1]
            if rs.first_torsional >= 0 and opts.steady_perturbation:
                v0 += self._twist_direction() * omega * opts.steady_perturbation
        if opts.initial_twist:
            if rs.first_torsional < 0:
                raise ValueError(
                    f"initial_twist: got {opts.initial_twist!r}, expected 0: the basis has no "
                    "torsional mode to twist"
                )
            q0 += self._twist_direction() * opts.initial_twist
        if opts.initial_deflection > 0:
            for i, plane in zip(rs.first_lateral, ("v", "w"), strict=False):
                q0[i] += opts.initial_deflection / np.abs(rows[plane][:, i]).max()
        f0 = self.forces(q0, v0, 0.0)
        A0 = np.block([[self.M, -self.b[:, None]], [self.b[None, :], np.zeros((1, 1))]])
        a0 = np.linalg.solve(A0, np.concatenate([f0 - self.C @ v0 - self.K @ q0, [0.0]]))[:n]
        return np.concatenate([q0, v0, a0])

    # -- the step ----------------------------------------------------------------------------
    def step(self, x: np.ndarray, t1: float) -> tuple[np.ndarray, float, int, bool]:
        """One Newmark step from state x = (q, v, a) to time t1: (x1, top torque, iterations,
        converged)."""
        rs, opts = self.rs, self.rs.options
        n, h = rs.n, opts.dt
        q, v, a = x[:n], x[n : 2 * n], x[2 * n :]
        qt = q + h * v + h * h * (0.5 - BETA) * a
        vt = v + h * (1 - GAMMA) * a
        r_c = 0.0  # b^T a = 0 (constant Omega), as in the CasADi step
        g = self.f_const + self.unbalance_force(t1) - self.C @ vt - self.K @ qt
        a_lin = self.P @ g + self.pc * r_c
        l_lin = self.Pl @ g + self.sc * r_c
        newton = opts.method == "newton" and opts.bit_rock
        ak, fk = a.copy(), np.zeros(n)
        iters, done = 0, False
        for _ in range(opts.max_iter):
            iters += 1
            qk = qt + BETA * h * h * ak
            vk = vt + GAMMA * h * ak
            f_rest = self.contact_force(qk, vk)
            a_c = a_lin + self.P @ f_rest
            if opts.bit_rock:
                yk = self.B @ vk
                if newton:
                    y_lin = self.B @ (vt + GAMMA * h * a_c)
                    R = yk - y_lin - self.G @ self.bit_forces(yk)
                    J = np.eye(2) - self.G @ self._jacobian(yk)
                    F_new = self.bit_forces(yk - np.linalg.solve(J, R))
                else:
                    F_new = self.bit_forces(yk)
                a_new = a_c + self.PB @ F_new
                f_new = f_rest + self.B.T @ F_new
            else:
                a_new, f_new = a_c, f_rest
            v_new = vt + GAMMA * h * a_new
            err = np.abs(GAMMA * h * (a_new - ak)).max() / (np.abs(v_new).max() + 1e-300)
            ak, fk = a_new, f_new
            if err < opts.tol:
                done = True
                break
        q1 = qt + BETA * h * h * ak
        v1 = vt + GAMMA * h * ak
        return np.concatenate([q1, v1, ak]), float(l_lin + self.Pl @ fk), iters, done

    def _jacobian(self, y: np.ndarray) -> np.ndarray:
        """Exact Jacobian of the bit forces (closed form of seed eq. 15's derivatives)."""
        a1, a2, a3, a4, a5, e = self.rs.bit_rock_constants(self.p)
        rop, w = y
        from drillopt.dynamics.forces import BIT_STOP_SPEED

        s = w * w + e * e
        w2 = w * w + BIT_STOP_SPEED**2
        df_drop = -s / (a2 * w2)
        df_dw = -rop * (2 * w * w2 - s * 2 * w) / (a2 * w2 * w2) + a3 * w / (a2 * np.sqrt(s))
        dt_drop = -a4 * w / s
        dz_dw = e * e / s**1.5
        dt_dw = -rop * a4 * (s - 2 * w * w) / (s * s) - a5 * dz_dw
        return np.array([[df_drop, df_dw], [dt_drop, dt_dw]])

    def run(self, n_steps: int, x0: np.ndarray | None = None, t0: float = 0.0):
        """n_steps steps from x0 (default :meth:`initial_state`): arrays X (n_steps, 3n),
        top torque, iterations, converged."""
        x = self.initial_state() if x0 is None else np.asarray(x0, float)
        h = self.rs.options.dt
        X = np.empty((n_steps, x.size))
        lam = np.empty(n_steps)
        its = np.empty(n_steps, int)
        conv = np.empty(n_steps, bool)
        for k in range(n_steps):
            x, lam[k], its[k], conv[k] = self.step(x, t0 + (k + 1) * h)
            X[k] = x
        return X, lam, its, conv
