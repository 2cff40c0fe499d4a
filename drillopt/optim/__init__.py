"""Robust setpoint optimisation (docs/optimization.md)."""
