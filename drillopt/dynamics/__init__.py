"""Nonlinear reduced dynamics: forces, the symbolic Newmark step, rollout and simulation."""
