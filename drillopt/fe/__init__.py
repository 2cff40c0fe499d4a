"""Finite-element model of the drill-string (docs/model.md sections 2-5).

Two-node 3D Timoshenko elements (12 DOFs), consistent mass, sparse global matrices, the
geometric stiffness of the prestress, the stabilizer, and the fluid matrices as functions of the
flow, all in NumPy/SciPy. :mod:`drillopt.fe.symbolic` writes the same energies in CasADi (the
tests check that their Hessians equal the assembled matrices); :mod:`drillopt.fe.nonlinear`
derives the full nonlinear forces f_ke, f_se and :mod:`drillopt.fe.nonlinear_reference`
recomputes their energies by brute force.
"""

from drillopt.fe.assembly import FEModel, assemble
from drillopt.fe.elements import ElementPatterns, element_patterns, shear_parameter
from drillopt.fe.fluid import FluidState, annulus_area, fluid_state
from drillopt.fe.mesh import (
    AXIAL_COMPONENTS,
    DOF,
    LATERAL_COMPONENTS,
    NDOF_NODE,
    TORSIONAL_COMPONENTS,
    Mesh,
    build_mesh,
)
from drillopt.fe.nonlinear import (
    NonlinearData,
    NonlinearFunctions,
    nonlinear_data,
    nonlinear_functions,
)
from drillopt.fe.shape import gauss_points, shape_rows
from drillopt.fe.symbolic import SymbolicEnergies, symbolic_energies, symbolic_matrices

__all__ = [
    "AXIAL_COMPONENTS",
    "DOF",
    "LATERAL_COMPONENTS",
    "NDOF_NODE",
    "TORSIONAL_COMPONENTS",
    "ElementPatterns",
    "FEModel",
    "FluidState",
    "Mesh",
    "NonlinearData",
    "NonlinearFunctions",
    "SymbolicEnergies",
    "annulus_area",
    "assemble",
    "build_mesh",
    "element_patterns",
    "fluid_state",
    "gauss_points",
    "nonlinear_data",
    "nonlinear_functions",
    "shape_rows",
    "shear_parameter",
    "symbolic_energies",
    "symbolic_matrices",
]
