"""Eulerian (remap) step kernels: volume fluxes, cell and momentum advection."""
