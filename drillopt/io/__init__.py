"""Inputs and outputs: the case data, case files, quantities with units, figures.

Case files are TOML, validated on load (every problem reported with its field, the value and
what was expected); values carry units (``"100 rpm"``, ``"9 in"``, ``"220 klbf"``) and are stored
in SI. The file format is described in ``docs/reference/case-file.md``.
"""

import lazy_loader

# names are imported on first use: importing a stage costs nothing until then
__getattr__, __dir__, __all__ = lazy_loader.attach(
    __name__,
    submod_attrs={
        "case": [
            "KINEMATICS",
            "Basis",
            "BitRock",
            "Borehole",
            "Case",
            "Contact",
            "Damping",
            "Excitation",
            "Fatigue",
            "Fluid",
            "HookLoadSupport",
            "Material",
            "ModelOptions",
            "OperatingPoint",
            "Rig",
            "STIFF_FACTOR",
            "Section",
            "Stabilizer",
            "TOP_DRIVE_MODELS",
            "TOP_DRIVE_TUNINGS",
            "TopDrive",
        ],
        "casefile": [
            "CaseError",
            "builtin_cases",
            "case_to_dict",
            "load_case",
            "mesh_nodes",
            "save_case",
        ],
        "uncertainfile": [
            "uncertain_entries",
            "uncertain_tables",
        ],
        "atomic": [
            "ResultNotWritten",
            "write_atomic",
            "write_result",
        ],
        "jsondata": [
            "finite_or_none",
            "json_clean",
        ],
        "figures": [
            "new_figure",
        ],
        "inputs": [
            "QuantityLike",
            "as_si",
        ],
        "units": [
            "Quantity",
            "UnitError",
            "describe_dimension",
            "parse_quantity",
            "to_unit",
            "ureg",
        ],
    },
)
