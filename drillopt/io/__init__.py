"""Inputs and outputs: the case data, case files, quantities with units, figures.

Case files are TOML, validated on load (every problem reported with its field, the value and
what was expected); values carry units (``"100 rpm"``, ``"9 in"``, ``"220 klbf"``) and are stored
in SI. The file format is described in ``docs/reference/case-file.md``.
"""

from drillopt.io.case import (
    KINEMATICS,
    Basis,
    BitRock,
    Borehole,
    Case,
    Contact,
    Damping,
    Excitation,
    Fluid,
    HookLoadSupport,
    Material,
    ModelOptions,
    OperatingPoint,
    Section,
    Stabilizer,
)
from drillopt.io.casefile import (
    CaseError,
    builtin_cases,
    case_to_dict,
    load_case,
    mesh_nodes,
    save_case,
)
from drillopt.io.figures import new_figure
from drillopt.io.inputs import QuantityLike, as_si
from drillopt.io.units import Quantity, UnitError, describe_dimension, parse_quantity, to_unit, ureg

__all__ = [
    "KINEMATICS",
    "Basis",
    "BitRock",
    "Borehole",
    "Case",
    "CaseError",
    "Contact",
    "Damping",
    "Excitation",
    "Fluid",
    "HookLoadSupport",
    "Material",
    "QuantityLike",
    "ModelOptions",
    "OperatingPoint",
    "Quantity",
    "Section",
    "Stabilizer",
    "UnitError",
    "as_si",
    "builtin_cases",
    "case_to_dict",
    "describe_dimension",
    "load_case",
    "mesh_nodes",
    "new_figure",
    "parse_quantity",
    "save_case",
    "to_unit",
    "ureg",
]
