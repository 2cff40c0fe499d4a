"""Finite-element model of the drill-string (docs/model.md sections 2-5).

The FE code is plain NumPy/SciPy; the symbolic twin used for consistency checks is
:mod:`drillopt.fe.symbolic`.
"""

from drillopt.fe.assembly import FEModel, assemble
from drillopt.fe.mesh import DOF, Mesh, build_mesh

__all__ = ["DOF", "FEModel", "Mesh", "assemble", "build_mesh"]
