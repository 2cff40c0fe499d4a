"""``simulate(case, ...)``: one run of the reduced nonlinear model, returned as a Result.

A run is a batch of one through the rollout engine (:class:`drillopt.dynamics.engine.Engine`):
chunks of ``chunk`` steps, each one call of the compiled lockstep kernel
(:mod:`drillopt.dynamics.kernel`), so that progress can be reported and a diverging run is
stopped early with what was computed kept.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from drillopt.dynamics.compile import CompiledFunction, compiled
from drillopt.dynamics.engine import Engine
from drillopt.dynamics.kernel import DIVERGENCE_LIMIT, NODE_SERIES, SCALAR_SERIES
from drillopt.dynamics.newmark import CONSTANTS, SymbolicSystem, build_functions
from drillopt.dynamics.results import Result
from drillopt.dynamics.system import PARAMETERS, DynamicsOptions, ReducedSystem, reduced_system
from drillopt.io.case import Case
from drillopt.reduced.model import Model, build_model

#: Steps per call of the compiled rollout.
DEFAULT_CHUNK = 1000
#: the series of a single run (:meth:`Simulator.run`): the bit's and the top's, and the lateral
#: ones at every node (their maxima over the nodes are not kept)
SIMULATE_SERIES = (
    *(k for k in SCALAR_SERIES if not k.startswith("max_")),
    *NODE_SERIES,
)


#: compiler flags of the setup Function (after the default -O3: the last -O counts)
SETUP_FLAGS = ("-O1",)


class SimulationError(RuntimeError):
    """A run diverged or produced NaN. ``result`` holds the steps computed before it."""

    def __init__(self, message: str, result: Result | None) -> None:
        super().__init__(message)
        self.result = result


@dataclass
class Simulator:
    """A case's model, its reduced system and compiled rollout, reusable across runs.

    Build with :func:`simulator`; call :meth:`run` with setpoints.
    """

    case: Case
    model: Model
    system: ReducedSystem
    symbolic: SymbolicSystem
    setup: CompiledFunction
    chunk: int
    build_time_s: float
    compiler: str | None = "auto"
    #: stop (SimulationError) at the first step whose correction did not converge
    stop_on_nonconvergence: bool = True
    #: the engines of :meth:`run`, by their series
    engines: dict = field(default_factory=dict, repr=False)
    #: f_c,cr by inlet velocity (:meth:`critical_bit_force`)
    critical: dict = field(default_factory=dict, repr=False)

    def parameters(
        self,
        bit_force: float | None = None,
        rotary_speed: float | None = None,
        inlet_velocity: float | None = None,
        hook_load_deviation: float = 0.0,
        k_p: float | None = None,
        k_i: float | None = None,
    ) -> np.ndarray:
        """p (:data:`~drillopt.dynamics.system.PARAMETERS`): (f_c, U_in, Omega, W_0 - w_0) and
        the top drive's gains (k_p, k_i), defaults from the case and its top drive.

        Raises
        ------
        ValueError
            For a non-finite value, a negative bit force, flow or gain, gains for an ideal top
            drive, a bit force at or above f_c,cr at the flow (the case file refuses it too), or
            a negative hook load; the message names the field, the value and the bound.
        """
        op, fl = self.case.operating_point, self.case.fluid
        g_p, g_i = self.system.gains
        p = np.array(
            [
                op.bit_force if bit_force is None else bit_force,
                fl.inlet_velocity if inlet_velocity is None else inlet_velocity,
                op.rotary_speed if rotary_speed is None else rotary_speed,
                hook_load_deviation,
                g_p if k_p is None else k_p,
                g_i if k_i is None else k_i,
                *self.system.model_values,
            ],
            float,
        )
        for nm, val in zip(PARAMETERS, p, strict=True):
            if not np.isfinite(val):
                raise ValueError(f"{nm}: got {val!r}, expected a finite number")
        if p[0] < 0:
            raise ValueError(f"bit_force: got {p[0]!r} N, expected >= 0")
        if p[1] < 0:
            raise ValueError(f"inlet_velocity: got {p[1]!r} m/s, expected >= 0")
        if (k_p is not None or k_i is not None) and self.system.top_drive is None:
            raise ValueError(
                "k_p, k_i: got gains for an ideal top drive, expected none (the gains belong to "
                "a controlled top drive: [top_drive] model = 'controlled' or the option "
                "top_drive = 'soft' / 'stiff')"
            )
        for nm, val in (("k_p", p[4]), ("k_i", p[5])):
            if val < 0:
                raise ValueError(f"{nm}: got {val!r}, expected a gain >= 0")
        f_cr = self.critical_bit_force(float(p[1]))
        if p[0] >= f_cr:
            raise ValueError(
                f"bit_force: got {p[0] / 1e3:.6g} kN, expected less than the critical bit force "
                f"f_c,cr = {f_cr / 1e3:.6g} kN at inlet velocity {p[1]:.4g} m/s (docs/model.md "
                "section 5): the string buckles there and the reduced model does not hold"
            )
        w2 = self.system.hook_load_max
        if p[0] - p[3] > w2:
            raise ValueError(
                f"bit_force: got {p[0]:g} N with hook_load_deviation {p[3]:g} N, expected a "
                f"hook load w_2 - f_c + deviation >= 0 (w_2 = {w2:g} N)"
            )
        return p

    def critical_bit_force(self, inlet_velocity: float) -> float:
        """f_c,cr (N) of the case's string at an inlet velocity (m/s): one eigen-solve of the
        prestressed string (docs/model.md section 5), kept per velocity."""
        if inlet_velocity not in self.critical:
            from drillopt.fe.fluid import fluid_state
            from drillopt.reduced.prestress import critical_bit_force

            fe = self.model.fe
            fluid = fluid_state(self.case, fe.mesh, float(inlet_velocity))
            self.critical[inlet_velocity] = float(critical_bit_force(fe, fluid))
        return self.critical[inlet_velocity]

    def engine(self, keep_states: bool = False) -> Engine:
        """The batch-of-one engine of :meth:`run` (built and compiled on first use)."""
        series = SIMULATE_SERIES + (("state",) if keep_states else ())
        if series not in self.engines:
            self.engines[series] = Engine(
                self.system, self.symbolic, self.setup, 1, self.chunk, series, self.compiler
            )
        return self.engines[series]

    @property
    def rollout(self) -> CompiledFunction:
        """The compiled kernel of :meth:`run` (its backend, compile time and library)."""
        return self.engine().compiled

    def run(
        self,
        p: np.ndarray | None = None,
        progress: Callable[[float, float], None] | None = None,
        keep_states: bool = False,
    ) -> Result:
        """Integrate over ``options.t_end`` at parameters ``p`` (default: the case's).

        A batch of one through the rollout engine (:class:`~drillopt.dynamics.engine.Engine`).

        Parameters
        ----------
        p : array_like, optional
            (f_c, U_in, Omega, W_0 - w_0[, k_p, k_i]) in SI units (the gains default to the
            top drive's); see :meth:`parameters`.
        progress : callable, optional
            Called after each chunk with (simulated time, end time).
        keep_states : bool
            Also store the modal states q, v in the Result.

        Raises
        ------
        SimulationError
            On NaN or divergence, and on a step whose correction did not converge (unless
            ``stop_on_nonconvergence`` is False): says at what time and in which quantity;
            its ``result`` holds the steps before.
        """
        p = self.parameters() if p is None else self.system.parameter_rows(p)[0]
        run = self.engine(keep_states).run(
            p[None, :],
            stop_on_nonconvergence=self.stop_on_nonconvergence,
            progress=progress,
            divergence_limit=DIVERGENCE_LIMIT,
        )
        fail = int(run.failure_step[0])
        error = None
        if fail >= 0:
            if run.status[0] == 1:
                error = self._describe_divergence(self._failed_state(run, p), fail, p)
            else:
                error = self._describe_nonconvergence(fail)
        end = run.steps.size if fail < 0 else fail
        series = {k: v[0, :end] for k, v in run.series.items()}
        result = self._result(series, p, run.wall_time_s, self.engine(keep_states).backend)
        if error is not None:
            raise SimulationError(error, result)
        return result

    def _failed_state(self, run, p: np.ndarray) -> np.ndarray:
        """The state of the failing step, stepped (virtual machine) from the start of the chunk it
        failed in, for the message."""
        out = self.setup.function(p)
        x = run.state[0]
        h = self.system.options.dt
        start = int(run.state_step[0])
        for j in range(start + 1, int(run.failure_step[0]) + 1):
            x = np.array(self.symbolic.step(x, start * h + h * (j - start), p, *out[:-1])[0])
        return np.asarray(x, float).ravel()

    def _describe_nonconvergence(self, step: int) -> str:
        o = self.system.options
        other = "" if o.method == "newton" else ", or method 'newton'"
        return (
            f"the {o.method} correction did not converge at t = {step * o.dt:.6g} s (step {step}) "
            f"within max_iter = {o.max_iter} iterations to tol = {o.tol:g}; use a smaller dt "
            f"(now {o.dt} s) or a larger max_iter{other}"
        )

    def _describe_divergence(self, x: np.ndarray, step: int, p: np.ndarray) -> str:
        n = self.system.n
        t = step * self.system.options.dt
        rows = self.system.rows
        checks = {
            "rop (bit axial speed)": rows["bit_axial"] @ x[n : 2 * n],
            "bit speed": rows["bit_torsion"] @ x[n : 2 * n],
            "lateral displacement": np.hypot(rows["v"] @ x[:n], rows["w"] @ x[:n]).max(),
        }
        bad = [k for k, v in checks.items() if not np.isfinite(v) or abs(v) > 1e6]
        part = np.argmax(~np.isfinite(x) | (np.abs(x) > DIVERGENCE_LIMIT))
        kind = ("displacement", "velocity", "acceleration")[part // n]
        return (
            f"simulation diverged at t = {t:.6g} s (step {step}): modal {kind} of mode "
            f"{part % n} ({self.system.reduced.types[part % n]}) is {float(x[part]):.6g}; "
            f"quantities out of range: {', '.join(bad) or 'none yet'}; "
            f"dt = {self.system.options.dt} s, method {self.system.options.method}, "
            f"setpoint p = {p.tolist()}"
        )

    def _result(
        self, series: dict[str, np.ndarray], p: np.ndarray, wall: float, backend: str
    ) -> Result:
        rs = self.system
        n = rs.n
        t = np.arange(series["rop"].shape[0]) * rs.options.dt
        hook = rs.hook_load_max - p[0] + p[3]
        states = None
        if "state" in series:
            states = {"q": series["state"][:, :n], "v": series["state"][:, n : 2 * n]}
        return Result.from_arrays(
            time=t,
            node_x=rs.reduced.node_x,
            rop=series["rop"],
            bit_speed=series["bit_speed"],
            torque_on_bit=series["torque_on_bit"],
            force_on_bit=series["force_on_bit"],
            top_drive_torque=series["top_drive_torque"],
            top_drive_speed=series["top_drive_speed"],
            top_drive_power=series["top_drive_power"],
            mse=series["mse"],
            hook_load=np.full_like(t, hook),
            lateral_displacement=series["lateral_displacement"],
            contact_force=series["contact_force"],
            iterations=series["iterations"].astype(int),
            converged=series["converged"] > 0.5,
            attrs={
                "case": self.case.name,
                "bit_force_n": float(p[0]),
                "inlet_velocity_m_per_s": float(p[1]),
                "rotary_speed_rad_per_s": float(p[2]),
                "hook_load_deviation_n": float(p[3]),
                "top_drive": top_drive_attrs(rs, p),
                "bit_area_m2": rs.bit_area,
                "rated_torque_n_m": self.case.rig.rated_torque,
                "rated_power_w": rs.rated_power,
                "options": dataclasses.asdict(rs.options),
                "backend": backend,  # the engine that ran (not the default one, compiled)
                "wall_time_s": wall,
                "n_modes": n,
                "n_elements": self.model.fe.mesh.n_elements,
            },
            states=states,
        )


def top_drive_attrs(rs: ReducedSystem, p: np.ndarray) -> dict:
    """The top drive of a run as plain data: model, tuning, gains, inertia, rating."""
    td = rs.top_drive
    if td is None:
        return {"model": "ideal"}
    return {
        "model": "controlled",
        "tuning": td.tuning,
        "k_p_n_m_s_per_rad": float(p[4]),
        "k_i_n_m_per_rad": float(p[5]),
        "inertia_kg_m2": td.inertia,
        "rated_torque_n_m": td.rated_torque,
        "impedance_n_m_s_per_rad": td.impedance,
        "tuning_frequency_rad_per_s": td.tuning_frequency,
    }


def simulator(
    case: Case,
    options: DynamicsOptions | None = None,
    model: Model | None = None,
    compiler: str | None = "auto",
    chunk: int = DEFAULT_CHUNK,
    compile_rollout: bool = True,
) -> Simulator:
    """Build the model (unless given), the CasADi Functions and compile the rollout.

    ``compile_rollout=False`` builds no kernel yet (for callers with engines of their own, such
    as the scenario batches); :meth:`Simulator.run` builds its batch-of-one engine on first use.
    """
    options = DynamicsOptions() if options is None else options
    t0 = time.perf_counter()
    model = build_model(case) if model is None else model
    rs = reduced_system(case, model.reduced, options)
    sym = build_functions(rs)
    # one chunk length whatever t_end, so that runs of any length share one compiled kernel
    chunk = max(1, int(chunk))
    build = time.perf_counter() - t0
    # -O1: the setup runs once per run and column; its 3.4 MB of code (the bordered inverse,
    # the initial state) compile in 1.8 s instead of 3.3 s at -O3, and a call takes 1.16 ms
    # instead of 1.11 ms (seed case)
    setup = compiled(sym.setup, compiler, flags=SETUP_FLAGS)
    sim = Simulator(case, model, rs, sym, setup, chunk, build, compiler)
    if compile_rollout:
        sim.engine()
        sim.build_time_s += sim.engines[SIMULATE_SERIES].build_time_s
    return sim


def simulate(
    case: Case,
    options: DynamicsOptions | None = None,
    *,
    bit_force: float | None = None,
    rotary_speed: float | None = None,
    inlet_velocity: float | None = None,
    hook_load_deviation: float = 0.0,
    model: Model | None = None,
    compiler: str | None = "auto",
    progress: Callable[[float, float], None] | None = None,
    keep_states: bool = False,
    stop_on_nonconvergence: bool = True,
    k_p: float | None = None,
    k_i: float | None = None,
) -> Result:
    """Simulate ``case`` (docs/model.md sections 6-7) and return a
    :class:`~drillopt.dynamics.results.Result`.

    Parameters
    ----------
    case : Case
        The drill-string case; its operating point is the reference of the modal basis.
    options : DynamicsOptions, optional
        Time step, end time, iteration and force options.
    bit_force, rotary_speed, inlet_velocity : float, optional
        Setpoints in SI (N, rad/s, m/s); defaults from the case.
    hook_load_deviation : float
        W_0 - w_0 (N): a hook load above its mean lifts the string.
    model : Model, optional
        A model already built for ``case``.
    compiler : str or None
        "auto": compile to C when a compiler is found; None: CasADi's virtual machine.
    progress : callable, optional
        Called with (simulated time, end time) after each chunk.
    keep_states : bool
        Keep the modal states in the Result.
    stop_on_nonconvergence : bool
        Stop (SimulationError) at the first step whose correction did not converge; False:
        keep going and flag the steps.
    k_p, k_i : float, optional
        Gains of a controlled top drive (N m s/rad, N m/rad); default the tuning's.

    Returns
    -------
    Result
        With the build and compile times in its attrs.

    Raises
    ------
    SimulationError
        On divergence (or non-convergence, unless allowed); its ``result`` holds the steps
        computed before, with the build time.
    """
    # the setpoint is checked (f_c,cr at the flow, ...) before the kernel is compiled
    sim = simulator(case, options, model, compiler, compile_rollout=False)
    sim.stop_on_nonconvergence = stop_on_nonconvergence
    p = sim.parameters(bit_force, rotary_speed, inlet_velocity, hook_load_deviation, k_p, k_i)
    sim.build_time_s += sim.engine(keep_states).build_time_s
    try:
        res = sim.run(p, progress=progress, keep_states=keep_states)
    except SimulationError as err:
        if err.result is not None:
            err.result.attrs["build_time_s"] = sim.build_time_s
        raise
    res.attrs["build_time_s"] = sim.build_time_s
    res.attrs["compile_time_s"] = sim.engine(keep_states).compile_time_s + sim.setup.compile_time_s
    return res


__all__ = [
    "CONSTANTS",
    "SimulationError",
    "Simulator",
    "simulate",
    "simulator",
    "top_drive_attrs",
]
