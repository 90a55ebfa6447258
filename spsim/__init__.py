"""spsim: a 2D multi-material Eulerian (Lagrange + remap) hydrocode with the
monotonic split-particle method of Yanilkin, Shmelev and Kolobyanin."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("spsim")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
