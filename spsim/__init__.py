"""spsim: a 2D multi-material Eulerian (Lagrange + remap) hydrocode with the
monotonic split-particle method of Yanilkin, Shmelev and Kolobyanin."""


def __getattr__(name: str) -> str:
    """``__version__``, looked up when first asked for: importing spsim stays instant, so
    the command line installs its signal handlers at once (``spsim.__main__``)."""
    if name != "__version__":
        raise AttributeError(f"module 'spsim' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("spsim")
    except PackageNotFoundError:  # running from a source tree that is not installed
        return "0.0.0+unknown"
