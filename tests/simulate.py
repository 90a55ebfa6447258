"""Test helper: run a deck in memory (no output folder) and read its fields."""

from pathlib import Path

import numpy as np

from spsim.deck import Deck, load_deck
from spsim.run import OutputSchedule, prepare, time_steps

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def load(deck, overrides=()):
    """A Deck from a path (with --set style overrides) or from a dict."""
    if isinstance(deck, dict):
        return Deck.model_validate(deck)
    return load_deck(Path(deck), overrides)


def run(deck, overrides=(), cycles=None):
    """Run to t_end (or for ``cycles`` cycles); returns the Simulation."""
    deck = load(deck, overrides)
    sim = prepare(deck, Path("test.toml"))
    steps = time_steps(sim, OutputSchedule(deck.output, deck.run.t_end))
    for count, _ in enumerate(steps, start=1):
        if cycles is not None and count >= cycles:
            break
    return sim


def cell_field(sim, name="density0"):
    """An interior cell field of the state, shape (nx, ny)."""
    return getattr(sim.state, name)[sim.mesh.interior].copy()


def cell_centres_x(sim):
    return 0.5 * (sim.mesh.x_nodes[1:] + sim.mesh.x_nodes[:-1])


def l1_error(values, exact, widths):
    """Sum of |values - exact| times cell width (1D)."""
    return float(np.sum(np.abs(values - exact) * widths))
