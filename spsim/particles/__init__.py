"""Particles of the 'pic' and 'sp' methods (paper sections 2-9): the store and its steps."""

from spsim.particles.seeding import seed_particles
from spsim.particles.store import ParticleStore, cell_sums

__all__ = ["ParticleStore", "cell_sums", "seed_particles"]
