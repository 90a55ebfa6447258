"""Whether numba had compiled kernels cached when spsim was first imported: a run
without them (a fresh install) compiles its kernels for a minute or more, and says so
(``spsim.progress``)."""

import os
from pathlib import Path


def kernels_cached(pattern: str = "*.nbi") -> bool:
    """Whether numba's cache (``NUMBA_CACHE_DIR``, else beside the package's modules)
    holds a compiled kernel's index file matching ``pattern`` (default: any)."""
    cache = os.environ.get("NUMBA_CACHE_DIR") or Path(__file__).parent
    return any(Path(cache).rglob(pattern))


# The particle methods' own kernels (sp, pic), the transport's the longest to compile: a
# first particle run after grid-only runs compiles them.
PARTICLE_KERNELS = "transport.transport_faces-*.nbi"

# Taken when spsim is imported (``spsim/__init__.py``), before any kernel compiles.
CACHED_AT_IMPORT = kernels_cached()
PARTICLES_CACHED_AT_IMPORT = kernels_cached(PARTICLE_KERNELS)


def cold(particles: bool = False) -> bool:
    """Whether a run (with ``particles``: of a particle method) found no kernels of its
    method cached when spsim was imported: it compiles them."""
    return not CACHED_AT_IMPORT or (particles and not PARTICLES_CACHED_AT_IMPORT)
