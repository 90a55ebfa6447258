"""Decks: pydantic models of the TOML input, loading with `--set` overrides, and checks."""

from spsim.deck.load import DeckError, deck_json_schema, load_deck
from spsim.deck.models import Deck
from spsim.deck.support import check_supported

__all__ = ["Deck", "DeckError", "check_supported", "deck_json_schema", "load_deck"]
