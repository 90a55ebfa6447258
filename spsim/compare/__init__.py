"""Comparison of runs: exact solutions, metrics and plots."""
