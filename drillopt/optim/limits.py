"""The registry of limit kinds: what each limit of a study measures in one scenario.

A limit kind (docs/optimization.md "Limits") turns an :class:`~drillopt.optim.problem.Evaluation`
into per-scenario arrays (:class:`LimitArrays`): the value g_k the solvers constrain (the smooth
version where the exact one is not differentiable), the exact value the reports show, and the
gradient of g_k with respect to the decision z (f_c, U_in, Omega, and the top drive's gains
when they are decisions). The kinds:

- ``stick_slip``: the severity (max - min bit speed) / (2 Omega); g_k is its log-sum-exp
  version at the temperature tau_w (an upper bound of the exact severity);
- ``buckling``: WOBmax_k / f_c,cr(U_in), with the smooth WOB max for the solvers and the
  model's critical bit force as a function of the flow;
- ``hole_cleaning``: the cuttings concentration ROP A_bit / (ROP A_bit + Q), Q = U_in A_i
  (exact and smooth alike);
- ``pump``: the pump pressure c_p U_in^2, deterministic (the same in every scenario);
- ``top_drive_torque``: the largest |top-drive torque| over the window over the rig's rated
  torque (``[rig] rated_torque``), with its log-sum-exp version at the temperature tau_T;
- ``top_drive_power``: the largest top-drive power over the window over the rated power, with
  its log-sum-exp version at tau_P;
- ``mse``: the window's mechanical specific energy (Teale 1965), in Pa (differentiable as it is);
- ``contact_force``: the largest normal contact force against the borehole wall over the window
  (N), with its log-sum-exp version at the temperature tau_F;
- ``von_mises``: the largest von Mises stress along the string over the window (Pa; times the
  limit's stress-concentration factor ``scf``), with its log-sum-exp version at tau_sigma
  (:mod:`drillopt.optim.lateralq`; docs/optimization.md "Lateral limits").

- ``fatigue``: the largest Miner damage rate along the string over the window (1/s in SI; a
  file gives it per hour), from rainflow counting of the fibre stress (times ``scf``) on the
  case's S-N curve (:mod:`drillopt.lateral.fatigue`). Not differentiable and not a quantity of
  the scenarios' Functions: the evaluator runs each scenario again with its states for it
  (:class:`~drillopt.uq.scenarios.ScenarioRunner` ``fatigue=True``), and only the
  derivative-free solver takes it (``differentiable = False``; docs/optimization.md "Lateral
  limits").

Each kind is registered once by name (:func:`register_limit`); the formulation looks a study's
limits up once (:func:`limit_kind`) and asks the evaluation for their arrays, which it computes
once (:meth:`~drillopt.optim.problem.Evaluation.limit`). A deterministic kind says so
(``deterministic = True``) and is paired with the deterministic risk measure.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from drillopt.optim.lateralq import TAU_CONTACT, TAU_STRESS
from drillopt.optim.limitfile import PROBABILISTIC_FORMS, LimitFile
from drillopt.optim.registry import Registry

if TYPE_CHECKING:
    from drillopt.optim.problem import Evaluation


@dataclass(frozen=True)
class LimitArrays:
    """One limit's per-scenario arrays at one evaluation (plain data).

    Attributes
    ----------
    value : numpy.ndarray
        (K,) g_k, the value the solvers constrain (smooth where the exact one is not).
    exact : numpy.ndarray
        (K,) the exact value the reports show.
    gradient : numpy.ndarray or None
        (K, d) d g_k / d z, None for an evaluation made without derivatives.
    """

    value: np.ndarray
    exact: np.ndarray
    gradient: np.ndarray | None


#: default temperatures of the smooth maxima of the top-drive torque (N m) and power (W): their
#: bias, at most tau log 2N ~ 10 tau over a window of N ~ 7500 steps, is 0.5 % of the seed
#: point's values (about 10 kN m and 100 kW)
TAU_TORQUE = 5.0
TAU_POWER = 50.0


@dataclass(frozen=True)
class LimitKind:
    """One kind of limit: its per-scenario value, exact value and gradient (module docstring).

    Attributes
    ----------
    name : str
        The name of its table in a study file (``[limits.NAME]``).
    description : str
        What the per-scenario quantity is.
    unit : str
        Its unit (``"-"`` for a ratio).
    deterministic : bool
        The quantity does not depend on the scenario (it is constrained as it is).
    smoothing : float or None
        The default temperature of its smooth version (None: no smoothing).
    file : LimitFile or None
        Its table in a study file and the defaults there.
    differentiable : bool
        Its value has a gradient (False: only the derivative-free solver takes it).
    """

    name: str
    description: str
    unit: str
    deterministic: bool = False
    smoothing: float | None = None
    file: LimitFile | None = None
    differentiable: bool = True

    def value(self, ev: Evaluation) -> np.ndarray:
        """(K,) g_k, the value the solvers constrain."""
        raise NotImplementedError

    def exact(self, ev: Evaluation, value: np.ndarray) -> np.ndarray:
        """(K,) the exact value; ``value`` is g_k at ``ev``, the exact value by default."""
        return value

    def gradient(self, ev: Evaluation) -> np.ndarray:
        """(K, d) d g_k / d z (``ev`` must hold the gradients of the smooth quantities)."""
        raise NotImplementedError

    def evaluate(self, ev: Evaluation) -> LimitArrays:
        """The arrays of this limit at ``ev`` (gradients only if ``ev`` has derivatives)."""
        value = self.value(ev)
        gradient = None if ev.gradients is None else self.gradient(ev)
        return LimitArrays(value, self.exact(ev, value), gradient)


@dataclass(frozen=True)
class StickSlip(LimitKind):
    """The stick-slip severity (smooth: ``severity_smooth``; exact: ``severity``)."""

    def value(self, ev: Evaluation) -> np.ndarray:
        return ev.values["severity_smooth"]

    def exact(self, ev: Evaluation, value: np.ndarray) -> np.ndarray:
        return ev.values["severity"]

    def gradient(self, ev: Evaluation) -> np.ndarray:
        return ev.gradients["severity_smooth"]


@dataclass(frozen=True)
class Buckling(LimitKind):
    """WOBmax / f_c,cr(U_in) (smooth: ``wob_max_smooth``; exact: ``wob_max``)."""

    def value(self, ev: Evaluation) -> np.ndarray:
        return ev.values["wob_max_smooth"] / ev.critical_bit_force

    def exact(self, ev: Evaluation, value: np.ndarray) -> np.ndarray:
        return ev.values["wob_max"] / ev.critical_bit_force

    def gradient(self, ev: Evaluation) -> np.ndarray:
        w = ev.values["wob_max_smooth"]
        g = ev.gradients["wob_max_smooth"] / ev.critical_bit_force
        g[:, 1] -= w * ev.critical_bit_force_grad / ev.critical_bit_force**2
        return g


def cuttings_concentration(rop: np.ndarray, a_bit: float, flow_rate: float) -> np.ndarray:
    """The cuttings concentration ROP A_bit / (ROP A_bit + Q) (docs/optimization.md "Limits").

    Parameters
    ----------
    rop : numpy.ndarray
        Rates of penetration (m/s).
    a_bit : float
        The hole's cross-section pi D_ch^2 / 4 (m2).
    flow_rate : float
        Q = U_in A_i (m3/s).

    Returns
    -------
    numpy.ndarray
        The concentrations (-), in ]0, 1[ for ROP > 0.
    """
    r = rop * a_bit
    return r / (r + flow_rate)


@dataclass(frozen=True)
class HoleCleaning(LimitKind):
    """The cuttings concentration of each scenario's ROP (exact and smooth alike)."""

    def value(self, ev: Evaluation) -> np.ndarray:
        return cuttings_concentration(ev.values["rop"], ev.a_bit, ev.flow_rate)

    def gradient(self, ev: Evaluation) -> np.ndarray:
        rop = ev.values["rop"]
        a = ev.a_bit
        q = ev.flow_rate
        denom = (rop * a + q) ** 2
        g = ev.gradients["rop"] * (a * q / denom)[:, None]
        g[:, 1] -= rop * a * ev.a_inner / denom  # dQ/dU = A_i
        return g


@dataclass(frozen=True)
class PumpPressure(LimitKind):
    """The pump pressure c_p U_in^2, the same in every scenario."""

    def value(self, ev: Evaluation) -> np.ndarray:
        return np.full(ev.weights.size, ev.pump_pressure)

    def gradient(self, ev: Evaluation) -> np.ndarray:
        g = np.zeros((ev.weights.size, ev.z.size))
        g[:, 1] = ev.pump_pressure_grad
        return g


@dataclass(frozen=True)
class RatedMaximum(LimitKind):
    """A window maximum over one of the rig's ratings: ``QUANTITY_smooth / rating`` for the
    solvers, ``QUANTITY / rating`` exact (the top-drive torque and power).

    Attributes
    ----------
    quantity : str
        The per-scenario maximum (a name of :data:`drillopt.optim.quantities.QUANTITIES` that
        has a ``_smooth`` version).
    rating : str
        The :class:`~drillopt.optim.problem.Evaluation` attribute holding the rating.
    """

    quantity: str = ""
    rating: str = ""

    def value(self, ev: Evaluation) -> np.ndarray:
        return ev.values[f"{self.quantity}_smooth"] / getattr(ev, self.rating)

    def exact(self, ev: Evaluation, value: np.ndarray) -> np.ndarray:
        return ev.values[self.quantity] / getattr(ev, self.rating)

    def gradient(self, ev: Evaluation) -> np.ndarray:
        return ev.gradients[f"{self.quantity}_smooth"] / getattr(ev, self.rating)


@dataclass(frozen=True)
class SpecificEnergy(LimitKind):
    """The window's mechanical specific energy (``mse``, Pa)."""

    def value(self, ev: Evaluation) -> np.ndarray:
        return ev.values["mse"]

    def gradient(self, ev: Evaluation) -> np.ndarray:
        return ev.gradients["mse"].copy()


@dataclass(frozen=True)
class WindowMaximum(LimitKind):
    """A window maximum bounded in its own unit: ``QUANTITY_smooth`` for the solvers,
    ``QUANTITY`` exact (the lateral contact force and von Mises stress).

    Attributes
    ----------
    quantity : str
        The per-scenario maximum (a name of :data:`drillopt.optim.quantities.QUANTITIES` that
        has a ``_smooth`` version).
    """

    quantity: str = ""

    def value(self, ev: Evaluation) -> np.ndarray:
        if self.quantity not in ev.values:
            raise ValueError(
                f"limit {self.name!r}: the evaluation has no {self.quantity!r}; expected an "
                f"evaluator built for a study with [limits.{self.name}] enabled (the lateral "
                "quantities are computed only for enabled lateral limits)"
            )
        return ev.values[f"{self.quantity}_smooth"]

    def exact(self, ev: Evaluation, value: np.ndarray) -> np.ndarray:
        return ev.values[self.quantity]

    def gradient(self, ev: Evaluation) -> np.ndarray:
        return ev.gradients[f"{self.quantity}_smooth"].copy()


@dataclass(frozen=True)
class FatigueRate(LimitKind):
    """The largest fatigue damage rate along the string over the window (1/s), from the runs
    with their states that the evaluator makes for it (module docstring); no gradient."""

    def value(self, ev: Evaluation) -> np.ndarray:
        if "fatigue_damage_per_hour" not in ev.values:
            raise ValueError(
                f"limit {self.name!r}: the evaluation has no fatigue damage rate; expected an "
                "evaluator built for a study with [limits.fatigue] enabled"
            )
        return ev.values["fatigue_damage_per_hour"] / 3600.0

    def gradient(self, ev: Evaluation) -> np.ndarray:
        raise ValueError(
            f"limit {self.name!r}: the rainflow damage has no gradient; expected the "
            "derivative-free solver (solver = 'cobyqa')"
        )


#: the registered limit kinds, by name (:func:`register_limit`)
LIMIT_KINDS: Registry[LimitKind] = Registry("limit kind", "limit")


def register_limit(kind: LimitKind) -> LimitKind:
    """Register a limit kind under its name (once; ValueError otherwise) and return it."""
    return LIMIT_KINDS.register(kind)


def limit_kind(name: str) -> LimitKind:
    """The registered limit kind called ``name`` (KeyError listing the registered ones)."""
    return LIMIT_KINDS.lookup(name)


STICK_SLIP = register_limit(
    StickSlip(
        "stick_slip",
        "stick-slip severity (max - min bit speed) / (2 Omega) over the window",
        "-",
        smoothing=0.1,
        file=LimitFile(
            "The stick-slip severity (max - min bit speed) / (2 Omega) over the window (-).",
            enabled=True,
            form="cvar",
            max=0.5,
            smoothing_dimension="rad/s",
            smoothing_of="of the bit speed",
        ),
    )
)
BUCKLING = register_limit(
    Buckling(
        "buckling",
        "largest dynamic weight-on-bit over the window relative to f_c,cr(U_in)",
        "-",
        smoothing=100.0,
        file=LimitFile(
            "WOBmax / f_c,cr(U_i): the largest dynamic weight-on-bit over the window over the "
            "model's critical bit force (-); a CVaR or chance constraint.",
            enabled=True,
            form="cvar",
            max=1.0,
            forms=("cvar", "chance"),
            forms_note=" (docs/optimization.md: buckling as a CVaR or chance constraint)",
            smoothing_dimension="N",
            smoothing_of="of the weight-on-bit",
        ),
    )
)
HOLE_CLEANING = register_limit(
    HoleCleaning(
        "hole_cleaning",
        "cuttings concentration ROP A_bit / (ROP A_bit + Q)",
        "-",
        file=LimitFile(
            "The cuttings concentration ROP A_bit / (ROP A_bit + Q), A_bit = pi D_ch^2 / 4 (-).",
            enabled=True,
            form="expectation",
            max=0.04,
            max_upper=1.0,
            max_note=" (a cuttings concentration)",
        ),
    )
)
PUMP = register_limit(
    PumpPressure(
        "pump",
        "pump pressure c_p U_in^2 of the model",
        "Pa",
        deterministic=True,
        file=LimitFile(
            "The pump pressure from the model's pressure relations (Pa), deterministic.",
            enabled=False,
            form="deterministic",
            max=20e6,
            forms=(),
            max_example="20 MPa",
            max_dimension="Pa",
            max_description="p_max",
        ),
    )
)

TOP_DRIVE_TORQUE = register_limit(
    RatedMaximum(
        "top_drive_torque",
        "largest top-drive torque over the window relative to the rig's rated torque",
        "-",
        smoothing=TAU_TORQUE,
        file=LimitFile(
            "max |T_top| / T_rated: the largest top-drive torque over the window over the rig's "
            "rated torque ([rig] rated_torque of the case) (-); a CVaR or chance constraint.",
            enabled=False,
            form="cvar",
            max=1.0,
            forms=("cvar", "chance"),
            forms_note=" (a maximum over the window against a rating)",
            smoothing_dimension="N m",
            smoothing_of="of the top-drive torque",
        ),
        quantity="top_drive_torque_max",
        rating="rated_torque",
    )
)
TOP_DRIVE_POWER = register_limit(
    RatedMaximum(
        "top_drive_power",
        "largest top-drive power over the window relative to the rig's rated power",
        "-",
        smoothing=TAU_POWER,
        file=LimitFile(
            "max |T_top w_top| / P_rated: the largest top-drive power over the window over the "
            "rig's rated power ([rig] rated_power of the case) (-); a CVaR or chance constraint.",
            enabled=False,
            form="cvar",
            max=1.0,
            forms=("cvar", "chance"),
            forms_note=" (a maximum over the window against a rating)",
            smoothing_dimension="W",
            smoothing_of="of the top-drive power",
        ),
        quantity="top_drive_power_max",
        rating="rated_power",
    )
)
MSE = register_limit(
    SpecificEnergy(
        "mse",
        "mechanical specific energy (Teale) of the window",
        "Pa",
        file=LimitFile(
            "The window's mechanical specific energy (Teale 1965), (<WOB ROP> + <TOB w>) / "
            "(A_bit <ROP>) (Pa).",
            enabled=False,
            form="expectation",
            max=300e6,
            max_example="300 MPa",
            max_dimension="Pa",
            max_description="the bound on the MSE",
        ),
    )
)

CONTACT_FORCE = register_limit(
    WindowMaximum(
        "contact_force",
        "largest normal contact force against the borehole wall over the window",
        "N",
        smoothing=TAU_CONTACT,
        file=LimitFile(
            "max f_n: the largest normal (lateral) contact force against the borehole wall over "
            "the window and the nodes (N); a CVaR or chance constraint. The default bound is a "
            "placeholder, not a standard value: set it from the tools' rating.",
            enabled=False,
            form="cvar",
            max=100e3,
            forms=("cvar", "chance"),
            forms_note=" (a maximum over the window against a bound)",
            max_example="100 kN",
            max_dimension="N",
            max_description="the largest contact force allowed",
            smoothing_dimension="N",
            smoothing_of="of the contact force",
        ),
        quantity="contact_force_max",
    )
)
VON_MISES = register_limit(
    WindowMaximum(
        "von_mises",
        "largest von Mises stress along the string over the window",
        "Pa",
        smoothing=TAU_STRESS,
        file=LimitFile(
            "max sigma_vm: the largest von Mises stress at the outer fibre along the string over "
            "the window (Pa; docs/lateral.md section 6), times the stress-concentration factor "
            "scf; a CVaR or chance constraint. The default allowable is the minimum yield "
            "strength of grade E-75 drill pipe (75 ksi, API Spec 5DP), without a design factor.",
            enabled=False,
            form="cvar",
            max=517e6,
            forms=("cvar", "chance"),
            forms_note=" (a maximum over the window against an allowable)",
            max_example="517 MPa",
            max_dimension="Pa",
            max_description="the allowable von Mises stress",
            smoothing_dimension="Pa",
            smoothing_of="of the von Mises stress",
            scf=True,
        ),
        quantity="von_mises_max",
    )
)

FATIGUE = register_limit(
    FatigueRate(
        "fatigue",
        "largest fatigue damage rate along the string over the window",
        "1/s",
        differentiable=False,
        file=LimitFile(
            "D / h: the largest Miner damage rate along the string over the window (rainflow "
            "counting of the fibre stress times scf on the case's [fatigue] S-N curve, "
            "docs/lateral.md section 7), per hour of the same drilling; a CVaR or chance "
            "constraint, for the derivative-free solver only. The default bound (a life of "
            "10 000 rotating hours) is a placeholder: set it from the string's target life.",
            enabled=False,
            form="cvar",
            max=1e-4 / 3600.0,
            forms=("cvar", "chance"),
            forms_note=" (a maximum along the string against a bound)",
            max_example="1e-4 1/h",
            max_dimension="1/s",
            max_description="the largest damage rate allowed (1 / the target life)",
            scf=True,
        ),
    )
)

__all__ = [
    "BUCKLING",
    "FATIGUE",
    "FatigueRate",
    "CONTACT_FORCE",
    "VON_MISES",
    "WindowMaximum",
    "HOLE_CLEANING",
    "LIMIT_KINDS",
    "MSE",
    "PROBABILISTIC_FORMS",
    "PUMP",
    "STICK_SLIP",
    "TAU_POWER",
    "TAU_TORQUE",
    "TOP_DRIVE_POWER",
    "TOP_DRIVE_TORQUE",
    "Buckling",
    "HoleCleaning",
    "LimitArrays",
    "LimitFile",
    "LimitKind",
    "PumpPressure",
    "RatedMaximum",
    "SpecificEnergy",
    "StickSlip",
    "cuttings_concentration",
    "limit_kind",
    "register_limit",
]
