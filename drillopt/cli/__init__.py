"""The ``drillopt`` command line: one module per verb, their shared helpers in ``common``."""

from drillopt.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
