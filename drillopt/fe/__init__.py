"""Finite-element model of the drill-string (docs/model.md sections 2-5).

Two-node 3D Timoshenko elements (12 DOFs), consistent mass, sparse global matrices, the
geometric stiffness of the prestress, the stabilizer, and the fluid matrices as functions of the
flow, all in NumPy/SciPy. :mod:`drillopt.fe.symbolic` writes the same energies in CasADi (the
tests check that their Hessians equal the assembled matrices); :mod:`drillopt.fe.nonlinear`
derives the full nonlinear forces f_ke, f_se and :mod:`drillopt.fe.nonlinear_reference`
recomputes their energies by brute force.
"""

import lazy_loader

# names are imported on first use: importing a stage costs nothing until then
__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "assembly": [
            "FEModel",
            "assemble",
        ],
        "elements": [
            "ElementPatterns",
            "element_patterns",
            "shear_parameter",
        ],
        "fluid": [
            "FluidState",
            "annulus_area",
            "fluid_state",
        ],
        "mesh": [
            "AXIAL_COMPONENTS",
            "DOF",
            "LATERAL_COMPONENTS",
            "NDOF_NODE",
            "TORSIONAL_COMPONENTS",
            "Mesh",
            "build_mesh",
        ],
        "nonlinear": [
            "NonlinearData",
            "NonlinearFunctions",
            "nonlinear_data",
            "nonlinear_functions",
        ],
        "shape": [
            "gauss_points",
            "shape_rows",
        ],
        "symbolic": [
            "SymbolicEnergies",
            "symbolic_energies",
            "symbolic_matrices",
        ],
    },
)
