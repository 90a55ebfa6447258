"""Exact solutions used for verification."""
