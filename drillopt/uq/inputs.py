"""Uncertain inputs other than the hook load: what may be declared, its law and where it enters.

An uncertain input names a model parameter and states what is known of it; its law is the
maximum-entropy law of that information (:func:`drillopt.uq.maxent.maxent_law`: a support only
gives the uniform law, a support and a mean the truncated exponential, a positive input with a
mean and a coefficient of variation the Gamma, a support with a mean and a standard deviation the
Beta). A realisation's value enters the reduced equations through the parameter vector p of the
dynamics Functions (:data:`drillopt.dynamics.system.PARAMETERS`), on the fixed basis:

=======================  =======  ===============================================  ========
input                    unit     entry of p                                       enters
=======================  =======  ===============================================  ========
``formation_strength``   1        a2 / s and a4 s (a harder rock: more force and   column
                                  torque for the same depth of cut)
``bit_rock_a1`` .. a5    SI       the bit-rock constant (seed eq. 15)              column
``contact_friction``     1        mu_ip                                            column
``eccentricity``         m        the collars' unbalance e                         column
``rayleigh_mass``        1/s      alpha_R                                          batch
``rayleigh_stiffness``   s        beta_R                                           batch
``stabilizer_stiffness`` N/m      k_stab / the case's (every stabilizer)           batch
``model_matrices``       1        the run's own M, C, K (random matrices)          batch
=======================  =======  ===============================================  ========

``model_matrices`` is the model's own error by random matrices (Soize's nonparametric approach,
:mod:`drillopt.uq.randmat`): a realisation's reduced mass, damping and stiffness are
L_A^T G_A L_A with germs G_A ~ SG+ of dispersions ``delta_M``, ``delta_C``, ``delta_K`` (0: that
matrix is the nominal one) around the nominal matrices at the run's setpoint and parameters.
As an input it is one uniform variable u on [0, 1[, the germs drawn from a generator seeded by
u (:func:`realisation_matrices`): so it is sampled, ranked by Sobol indices and stored as any
scalar input, and its values carry the germs' law.

"column" inputs may differ between the realisations of one batch of the lockstep kernel;
"batch" inputs enter the matrices C and K, which a batch shares, so a study with one runs its
realisations in batches of one (docs/uncertainty.md "Where each input enters"). The fluid
density changes the prestress and the added mass of the basis itself: it is not an input here
(it would need a new basis per realisation).

The formation strength s follows the intrinsic specific energy of Detournay and Defourny (1992):
the force and the torque a cutter needs for a depth of cut scale with the rock's strength, so
the law's weight per unit ROP (1 / a2) and torque per depth of cut (a4) are scaled by s; the
threshold a1 / a2 scales with it, a3 and a5 are left as they are.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drillopt.dynamics.system import P_INDEX
from drillopt.io.case import Case
from drillopt.io.uncertainfile import uncertain_entries
from drillopt.io.units import UnitError, parse_quantity
from drillopt.uq.maxent import MaxEntLaw, law_from_dict, maxent_law

#: the inputs that may be declared: name -> SI unit (for the quantities of an entry)
INPUT_UNITS = {
    "formation_strength": "dimensionless",
    "bit_rock_a1": "m/s",
    "bit_rock_a2": "m/(N*s)",
    "bit_rock_a3": "m/rad",
    "bit_rock_a4": "N*rad",
    "bit_rock_a5": "N*m",
    "contact_friction": "dimensionless",
    "eccentricity": "m",
    "rayleigh_mass": "1/s",
    "rayleigh_stiffness": "s",
    "stabilizer_stiffness": "N/m",
    "model_matrices": "dimensionless",
}
#: the inputs that enter the matrices (shared by a batch of the kernel)
BATCH_INPUTS = ("rayleigh_mass", "rayleigh_stiffness", "stabilizer_stiffness", "model_matrices")
#: the keys of an entry of a case's or a study's ``[[uncertain]]`` list
ENTRY_KEYS = ("parameter", "support", "mean", "std", "cv")
#: the keys of a ``model_matrices`` entry: the germs' dispersions
MATRIX_KEYS = ("parameter", "delta_M", "delta_C", "delta_K")


@dataclass(frozen=True)
class UncertainInput:
    """One uncertain input: the parameter it names and its maximum-entropy law (plain data).

    Parameters
    ----------
    parameter : str
        One of :data:`INPUT_UNITS`.
    law : MaxEntLaw
        Its law, in SI units (``model_matrices``: uniform on [0, 1[, the germs' selector).
    deltas : (float, float, float), optional
        ``model_matrices`` only: the dispersions (delta_M, delta_C, delta_K).
    """

    parameter: str
    law: MaxEntLaw
    deltas: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if self.parameter not in INPUT_UNITS:
            raise ValueError(
                f"parameter: got {self.parameter!r}, expected one of {sorted(INPUT_UNITS)} "
                "(the hook load is the study's sigma)"
            )

    @property
    def enters(self) -> str:
        """ "column" or "batch" (module docstring)."""
        return "batch" if self.parameter in BATCH_INPUTS else "column"

    def spawn_key(self) -> int:
        """The input's part of a realisation's seed: a hash of its name (the draws do not
        depend on the order of the declarations)."""
        return zlib.crc32(self.parameter.encode()) & 0x7FFFFFFF

    def sample(self, seed: int, indices: np.ndarray) -> np.ndarray:
        """Realisation k's value from ``SeedSequence(seed, spawn_key=(k, spawn_key()))``."""
        out = np.empty(len(indices))
        for i, k in enumerate(np.asarray(indices, int)):
            ss = np.random.SeedSequence(int(seed), spawn_key=(int(k), self.spawn_key()))
            out[i] = float(self.law.sample(np.random.default_rng(ss)))
        return out

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"parameter": self.parameter, "law": self.law.to_dict()}
        if self.deltas is not None:
            out["deltas"] = [float(d) for d in self.deltas]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> UncertainInput:
        deltas = data.get("deltas")
        return cls(
            parameter=str(data["parameter"]),
            law=law_from_dict(data["law"]),
            deltas=None if deltas is None else tuple(float(d) for d in deltas),
        )


def _quantity(value: object, unit: str, field: str) -> float:
    if unit == "dimensionless" or isinstance(value, str):
        return float(parse_quantity(value, unit, field))
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{field}: got {value!r}, expected a quantity in {unit}")
    return float(value)  # a plain number: SI


def uncertain_input(entry: Mapping[str, Any], path: str = "uncertain[0]") -> UncertainInput:
    """An input from an entry of a ``[[uncertain]]`` list: ``parameter`` and the information
    known (``support``, ``mean``, ``std`` or ``cv``), quantities with units or SI numbers; for
    ``model_matrices`` the dispersions ``delta_M``, ``delta_C``, ``delta_K``.

    Raises
    ------
    ValueError
        For an unknown parameter or key, or information no maximum-entropy law fits; the
        message names the entry's path (``uncertain[2].mean``), the value and what was expected.
    """
    if not isinstance(entry, Mapping):
        raise ValueError(f"{path}: got {entry!r}, expected a table with parameter, support, ...")
    if entry.get("parameter") == "model_matrices":
        return _matrix_input(entry, path)
    unknown = sorted(set(entry) - set(ENTRY_KEYS))
    if unknown:
        raise ValueError(f"{path}.{unknown[0]}: unknown key, expected one of {ENTRY_KEYS}")
    name = entry.get("parameter")
    if name == "hook_load":
        raise ValueError(
            f"{path}.parameter: got 'hook_load', expected another parameter: the hook load's "
            "Beta law is the study's sigma (--sigma)"
        )
    if name not in INPUT_UNITS:
        raise ValueError(f"{path}.parameter: got {name!r}, expected one of {sorted(INPUT_UNITS)}")
    unit = INPUT_UNITS[name]
    try:
        support = None
        if "support" in entry:
            raw = entry["support"]
            if not isinstance(raw, Sequence) or isinstance(raw, str) or len(raw) != 2:
                raise ValueError(f"{path}.support: got {raw!r}, expected [lower, upper]")
            lo = _quantity(raw[0], unit, f"{path}.support[0]")
            hi = (
                math.inf
                if raw[1] in ("inf", math.inf)
                else _quantity(raw[1], unit, f"{path}.support[1]")
            )
            support = (lo, hi)
        mean = _quantity(entry["mean"], unit, f"{path}.mean") if "mean" in entry else None
        std = _quantity(entry["std"], unit, f"{path}.std") if "std" in entry else None
        cv = _quantity(entry["cv"], "dimensionless", f"{path}.cv") if "cv" in entry else None
    except UnitError as err:
        raise ValueError(str(err)) from None
    law = maxent_law(support=support, mean=mean, std=std, cv=cv, name=f"{path}")
    return UncertainInput(parameter=str(name), law=law)


def input_entry(u: UncertainInput) -> dict[str, Any]:
    """The ``[[uncertain]]`` entry of an input, SI numbers (:func:`uncertain_input` reads it
    back to the same law)."""
    d = u.law.to_dict()
    out: dict[str, Any] = {"parameter": u.parameter}
    if u.deltas is not None:
        out.update(zip(MATRIX_KEYS[1:], u.deltas, strict=True))
        return out
    if d["kind"] == "gamma":
        out["mean"], out["cv"] = d["mean"], d["cv"]
        return out
    out["support"] = [d["lower"], d["upper"]]
    for key in ("mean", "std"):
        if key in d:
            out[key] = d[key]
    return out


def _matrix_input(entry: Mapping[str, Any], path: str) -> UncertainInput:
    """A ``model_matrices`` entry: the dispersions delta_M, delta_C, delta_K (at least one)."""
    unknown = sorted(set(entry) - set(MATRIX_KEYS))
    if unknown:
        raise ValueError(f"{path}.{unknown[0]}: unknown key, expected one of {MATRIX_KEYS}")
    deltas = []
    for key in MATRIX_KEYS[1:]:
        d = entry.get(key, 0.0)
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0 <= d < 1:
            raise ValueError(f"{path}.{key}: got {d!r}, expected a dispersion 0 <= delta < 1")
        deltas.append(float(d))
    if not any(deltas):
        raise ValueError(
            f"{path}.delta_M: got no dispersion > 0, expected at least one of delta_M, "
            "delta_C, delta_K"
        )
    return UncertainInput(
        parameter="model_matrices",
        law=maxent_law(support=(0.0, 1.0), name=f"{path}"),
        deltas=(deltas[0], deltas[1], deltas[2]),
    )


def matrix_blocks(M: np.ndarray, C: np.ndarray, K: np.ndarray) -> list[np.ndarray]:
    """The groups of modes the nominal matrices couple: the connected components of the
    pattern of |M| + |C| + |K| (exact zeros between the blocks of the basis: the axial, the
    torsional and the lateral modes of the straight string)."""
    import scipy.sparse as sp
    import scipy.sparse.csgraph as csgraph

    pattern = (np.abs(M) + np.abs(C) + np.abs(K)) > 0
    n_comp, labels = csgraph.connected_components(sp.csr_matrix(pattern), directed=False)
    return [np.flatnonzero(labels == c) for c in range(n_comp)]


def realisation_matrices(
    u: float, deltas: Sequence[float], M: np.ndarray, C: np.ndarray, K: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A realisation's random (M, C, K) from its selector u in [0, 1[ (module docstring).

    Block by block: within each group of modes the nominal matrices couple
    (:func:`matrix_blocks`), the symmetric part of each matrix with delta > 0 is replaced by
    L^T G L, G ~ SG+ of that delta (:class:`drillopt.uq.randmat.RandomMatrix`: a rigid mode's
    zero rows stay zero); the skew-symmetric part (the flowing fluid's, in C and K) and the
    exact zeros between the blocks are kept: the model's error does not couple what the
    straight string's symmetry decouples (a full random matrix coupled the axial and torsional
    modes with the lateral ones and drove the collars into the wall). The germs come from
    ``default_rng(SeedSequence(floor(u 2^53)))``, M's blocks first, then C's, then K's; a
    matrix with delta 0 is the nominal one.
    """
    from drillopt.uq.randmat import RandomMatrix

    rng = np.random.default_rng(np.random.SeedSequence(int(float(u) * 2.0**53)))
    mats = [np.asarray(a, float) for a in (M, C, K)]
    blocks = matrix_blocks(*mats)
    out = []
    for name, a, d in zip("MCK", mats, deltas, strict=True):
        if not d > 0:
            out.append(a)
            continue
        sym, skew = 0.5 * (a + a.T), 0.5 * (a - a.T)
        rand = np.zeros_like(a)
        for idx in blocks:
            sub = sym[np.ix_(idx, idx)]
            if not np.any(sub):
                continue  # a block this matrix does not touch (no damping on it, say)
            rm = RandomMatrix(sub, float(d), name=f"delta_{name}")
            rand[np.ix_(idx, idx)] = rm.sample(rng)
        out.append(rand + skew)
    return out[0], out[1], out[2]


def case_inputs(case: Case) -> tuple[UncertainInput, ...]:
    """The uncertain inputs a case declares (its ``[[uncertain]]`` tables)."""
    return uncertain_inputs(uncertain_entries(case.uncertain), "case uncertain")


def merged_inputs(
    first: Sequence[UncertainInput], then: Sequence[UncertainInput]
) -> tuple[UncertainInput, ...]:
    """``first`` (a case's inputs) with ``then`` (a study's) added; a study's input replaces the
    case's of the same parameter."""
    names = {u.parameter for u in then}
    return (*(u for u in first if u.parameter not in names), *then)


def uncertain_inputs(entries: Sequence[Mapping[str, Any]], path: str = "uncertain"):
    """The inputs of a ``[[uncertain]]`` list (each parameter at most once)."""
    out: list[UncertainInput] = []
    for i, entry in enumerate(entries):
        item = uncertain_input(entry, f"{path}[{i}]")
        if any(u.parameter == item.parameter for u in out):
            raise ValueError(
                f"{path}[{i}].parameter: got {item.parameter!r} again, expected each parameter once"
            )
        out.append(item)
    return tuple(out)


def check_inputs(inputs: Sequence[UncertainInput], case: Case) -> None:
    """Refuse inputs the case cannot take: a stabilizer stiffness without stabilizers or with
    stabilizers of different stiffnesses, and laws whose support allows non-physical values
    (a negative friction, eccentricity or damping; a formation strength or stiffness <= 0)."""
    for u in inputs:
        lo, _ = u.law.support
        if u.parameter == "stabilizer_stiffness":
            ks = {s.stiffness for s in case.stabilizers}
            if len(ks) != 1:
                raise ValueError(
                    f"stabilizer_stiffness: got a case with {len(case.stabilizers)} stabilizers "
                    f"of stiffnesses {sorted(ks)}, expected stabilizers of one stiffness"
                )
        positive = u.parameter in ("formation_strength", "stabilizer_stiffness") or (
            u.parameter.startswith("bit_rock_a") and u.parameter not in ("bit_rock_a1",)
        )
        if positive and not lo > 0 and not (lo == 0 and u.law.__class__.__name__ == "GammaLaw"):
            raise ValueError(
                f"{u.parameter}: got a law with support from {lo:g}, expected values > 0"
            )
        if (
            u.parameter
            in ("contact_friction", "eccentricity", "rayleigh_mass", "rayleigh_stiffness")
            and lo < 0
        ):
            raise ValueError(
                f"{u.parameter}: got a law with support from {lo:g}, expected values >= 0"
            )


def apply_inputs(
    case: Case,
    P: np.ndarray,
    inputs: Sequence[UncertainInput],
    values: np.ndarray,
) -> np.ndarray:
    """Rows of p with the inputs' values (one row of ``values`` per row of P) written in.

    Parameters
    ----------
    case : Case
        The case (the stabilizers' stiffness).
    P : numpy.ndarray
        (b, N_PARAMETERS) rows (the case's model parameters: ``ReducedSystem.parameters``).
    inputs : sequence of UncertainInput
        The inputs, in the order of ``values``' columns.
    values : numpy.ndarray
        (b, len(inputs)) values in SI.
    """
    P = np.array(P, float, copy=True)
    values = np.atleast_2d(np.asarray(values, float))
    if values.shape != (P.shape[0], len(inputs)):
        raise ValueError(
            f"values: got shape {values.shape}, expected ({P.shape[0]}, {len(inputs)})"
        )
    # the formation strength scales a2 and a4 last (after a declared a2 or a4)
    order = sorted(range(len(inputs)), key=lambda j: inputs[j].parameter == "formation_strength")
    for j in order:
        u, x = inputs[j], values[:, j]
        if u.parameter == "formation_strength":
            P[:, P_INDEX["bit_rock_a2"]] = P[:, P_INDEX["bit_rock_a2"]] / x
            P[:, P_INDEX["bit_rock_a4"]] = P[:, P_INDEX["bit_rock_a4"]] * x
        elif u.parameter == "model_matrices":
            continue  # not an entry of p: the run's own matrices (realisation_matrices)
        elif u.parameter == "stabilizer_stiffness":
            k_case = case.stabilizers[0].stiffness
            P[:, P_INDEX["stabilizer_stiffness_factor"]] = x / k_case
        else:
            P[:, P_INDEX[u.parameter]] = x
    return P


def needs_single_batches(inputs: Sequence[UncertainInput]) -> bool:
    """Whether an input enters the matrices (the kernel then runs batches of one)."""
    return any(u.enters == "batch" for u in inputs)


__all__ = [
    "BATCH_INPUTS",
    "ENTRY_KEYS",
    "INPUT_UNITS",
    "MATRIX_KEYS",
    "UncertainInput",
    "apply_inputs",
    "case_inputs",
    "check_inputs",
    "input_entry",
    "matrix_blocks",
    "merged_inputs",
    "needs_single_batches",
    "realisation_matrices",
    "uncertain_input",
    "uncertain_inputs",
]
