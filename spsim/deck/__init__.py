"""Decks: pydantic models of the TOML input, loading with `--set` overrides, and checks."""

from spsim.deck.load import DeckError, deck_json_schema, load_deck, override_sets
from spsim.deck.models import Deck

__all__ = ["Deck", "DeckError", "deck_json_schema", "load_deck", "override_sets"]
