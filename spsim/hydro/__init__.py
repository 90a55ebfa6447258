"""Lagrangian-step kernels: viscosity, PdV, acceleration, time step, boundaries."""
