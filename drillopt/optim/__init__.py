"""Robust setpoint optimisation (OPTIMIZATION.md)."""
