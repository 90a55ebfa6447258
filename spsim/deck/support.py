"""Options the deck schema accepts but the solver cannot run yet.

One check per planned feature: delete its lines when the feature lands.
"""

from spsim.deck.models import Deck

PLANNED = "is not available yet (planned)"


def check_supported(deck: Deck) -> list[str]:
    """Problems, one per unsupported option, each `key.path = value: ... not available yet`."""
    problems = []
    if deck.run.method == "egak":
        return problems  # egak ignores the particle options
    for k, material in enumerate(deck.material):
        if material.particles is not None and material.particles.band == "interface":
            problems.append(
                f'material[{k}].particles.band = "interface": particles near the interface '
                f"only (paper section 7) {PLANNED}"
            )
    return problems
