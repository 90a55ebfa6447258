"""Options the deck schema accepts but the solver cannot run yet.

One check per planned feature: delete its lines when the feature lands.
"""

from spsim.deck.models import Deck

PLANNED = "is not available yet (planned)"


def check_supported(deck: Deck) -> list[str]:
    """Problems, one per unsupported option, each `key.path = value: ... not available yet`."""
    problems = []
    if deck.run.method in ("pic", "sp"):
        # The particle pipelines run (spsim.methods.ParticleHydro, tests/test_particles.py)
        # but are not yet verified against the paper's tests.
        problems.append(f'run.method = "{deck.run.method}": the {deck.run.method} method {PLANNED}')
    return problems
