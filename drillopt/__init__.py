"""drillopt: drill-string dynamics under uncertainty and robust drilling setpoints."""

from drillopt.io.case import Case

__all__ = ["Case", "__version__"]
__version__ = "0.1.0"
