"""The prestressed state, the normal modes and the reduced model (docs/model.md sections 5, 7).

:func:`build_model` gathers the FE model, the prestress at the case's setpoint, the modes
classified by type and selected as the case's basis asks, and the reduced matrices as affine
functions of the bit force and the flow on that fixed basis; :func:`summarize` reports the
modes, weights, hook load, pump pressure and the critical bit force f_c,cr.
"""

from drillopt.reduced.critical import CriticalBitForce
from drillopt.reduced.model import Model, ModelSummary, ModeRow, build_model, summarize
from drillopt.reduced.modes import (
    TYPES,
    ModeSet,
    ReducedModel,
    basis_frequency_error,
    compute_modes,
    energy_shares,
    reduce,
    select_modes,
    system_matrices,
)
from drillopt.reduced.plots import plot_modes
from drillopt.reduced.prestress import (
    Prestress,
    critical_bit_force,
    effective_axial_force,
    hook_load,
    steel_weight,
    true_axial_force,
    weight,
)

__all__ = [
    "TYPES",
    "CriticalBitForce",
    "Model",
    "ModeRow",
    "ModeSet",
    "ModelSummary",
    "Prestress",
    "ReducedModel",
    "basis_frequency_error",
    "build_model",
    "compute_modes",
    "critical_bit_force",
    "effective_axial_force",
    "energy_shares",
    "hook_load",
    "plot_modes",
    "reduce",
    "select_modes",
    "steel_weight",
    "summarize",
    "system_matrices",
    "true_axial_force",
    "weight",
]
