"""Whether numba had compiled kernels cached when spsim was first imported: a run
without them (a fresh install) compiles its kernels for a minute or more, and says so
(``spsim.progress``)."""

import os
from pathlib import Path


def kernels_cached() -> bool:
    """Whether numba's cache (``NUMBA_CACHE_DIR``, else beside the package's modules)
    holds any compiled kernel."""
    cache = os.environ.get("NUMBA_CACHE_DIR") or Path(__file__).parent
    return any(Path(cache).rglob("*.nbi"))


# Taken when spsim is imported (``spsim/__init__.py``), before any kernel compiles.
CACHED_AT_IMPORT = kernels_cached()
