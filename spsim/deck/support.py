"""Options the deck schema accepts but the solver cannot run yet.

One check per planned feature: delete its lines when the feature lands.
"""

from spsim.deck.models import SIDES, Deck, Inflow, Vacuum

PLANNED = "is not available yet (planned)"


def check_supported(deck: Deck) -> list[str]:
    """Problems, one per unsupported option, each `key.path = value: ... not available yet`."""
    problems = []
    if deck.mesh.geometry == "rz":
        problems.append(f'mesh.geometry = "rz": axisymmetric geometry {PLANNED}')
    if deck.run.method in ("pic", "sp"):
        problems.append(f'run.method = "{deck.run.method}": the {deck.run.method} method {PLANNED}')
    sides = [getattr(deck.boundary, side) for side in SIDES]
    used = {region.material for region in deck.region}
    used |= {side.material for side in sides if isinstance(side, Inflow)}
    if len(used) > 1:
        names = ", ".join(sorted(used))
        problems.append(f"materials {names} are used: more than one material per run {PLANNED}")
    for i, material in enumerate(deck.material):
        if isinstance(material.eos, Vacuum):
            problems.append(f'material[{i}].eos.kind = "vacuum": vacuum {PLANNED}')
    return problems
