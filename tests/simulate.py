"""Test helper: run a deck in memory (no output folder) and read its fields."""

from pathlib import Path

from spsim.deck import Deck, load_deck
from spsim.run import run_in_memory

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def load(deck, overrides=()):
    """A Deck from a path (with --set style overrides) or from a dict."""
    if isinstance(deck, dict):
        return Deck.model_validate(deck)
    return load_deck(Path(deck), overrides)


def run(deck, overrides=(), cycles=None):
    """Run to t_end (or for ``cycles`` cycles); returns the Simulation."""
    return run_in_memory(load(deck, overrides), Path("test.toml"), cycles)


def cell_field(sim, name="density0"):
    """An interior cell field of the state, shape (nx, ny)."""
    return getattr(sim.state, name)[sim.mesh.interior].copy()


def cell_centres_x(sim):
    return 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])
