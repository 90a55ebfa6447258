"""Reading a deck: TOML file -> raw dict -> `--set` overrides -> validated `Deck`.

Every problem becomes one line of a `DeckError`, in the form
`FILE: KEY.PATH = VALUE: REASON` (the value is left out when there is none to show).
"""

import difflib
import json
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from spsim.deck.models import Deck, Location
from spsim.deck.running import running_problems

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib


class DeckError(Exception):
    """A deck that cannot be used; `problems` holds one message per problem."""

    def __init__(self, problems: Sequence[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


_MISSING = object()


def load_deck(path: Path, overrides: Sequence[str] = ()) -> Deck:
    """Read, override and validate the deck at `path`; raise DeckError on any problem."""
    raw = _read_toml(path)
    _apply_overrides(raw, overrides)
    return deck_from_document(raw, path)


def deck_from_document(raw: dict[str, Any], path: Path) -> Deck:
    """Validate a deck document (TOML's tables as a dict) named ``path`` in messages:
    its models, then whether it can run (``spsim.deck.running``)."""
    try:
        # JSON mode with strict=True: TOML values are JSON-like, and strict mode rejects
        # "10" for a number or 1 for a boolean while still taking ints for floats and
        # arrays for tuples. Dates and times become strings, which no field accepts.
        deck = Deck.model_validate_json(json.dumps(raw, default=str), strict=True)
    except ValidationError as error:
        # In the deck's own order: pydantic's order differs between its versions.
        errors = sorted(error.errors(), key=lambda e: _deck_order(raw, e["loc"]))
        raise DeckError([f"{path}: {_describe(raw, e)}" for e in errors]) from None
    problems = running_problems(deck)
    if problems:
        raise DeckError(
            [f"{path}: {_format_path(loc)}{_shown(value)}: {reason}"
             for loc, value, reason in problems]
        )  # fmt: skip
    return deck


def _shown(value: Any) -> str:
    """`` = VALUE`` of a problem's value, '' for None (none to show)."""
    return "" if value is None else f" = {_format_value(value)}"


def _deck_order(raw: dict[str, Any], loc: Location) -> list[int]:
    """Sort key of an error: where its key stands in the deck (missing keys last in their table)."""
    order, node = [], raw
    for part in loc:
        if isinstance(node, dict) and isinstance(part, str):
            keys = list(node)
            order.append(keys.index(part) if part in node else len(keys))
            node = node.get(part)
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            order.append(part)
            node = node[part]
        else:
            order.append(0)
            node = None
    return order


def deck_json_schema() -> dict[str, Any]:
    """The JSON schema of a deck, with the models' descriptions."""
    return Deck.model_json_schema()


def _read_toml(path: Path) -> dict[str, Any]:
    """The TOML document at ``path`` (UTF-8, a leading byte order mark ignored: some
    editors write one)."""
    try:
        return tomllib.loads(Path(path).read_bytes().decode("utf-8-sig"))
    except OSError as error:
        raise DeckError([f"{path}: cannot read deck: {error.strerror}"]) from None
    except UnicodeDecodeError:
        raise DeckError([f"{path}: cannot read deck: not UTF-8 text"]) from None
    except tomllib.TOMLDecodeError as error:
        raise DeckError([f"{path}: invalid TOML: {error}"]) from None


def _apply_overrides(raw: dict[str, Any], overrides: Sequence[str]) -> None:
    """Apply `key.path=value` strings to the raw deck, in order."""
    problems = []
    for override in overrides:
        key, sep, text = override.partition("=")
        try:
            if not sep:
                raise ValueError("expected KEY=VALUE")
            _set(raw, _parse_key(key.strip()), _parse_value(text.strip()))
        except ValueError as error:
            problems.append(f"--set {override}: {error}")
    if problems:
        raise DeckError(problems)


def override_sets(override: str, keys: Sequence[str | int]) -> bool:
    """Whether the `--set` string ``override`` sets the deck value at ``keys`` (e.g.
    ("run", "method")): by that key, or by a table that holds it (`run={method="sp"}`)."""
    key, _, text = override.partition("=")
    try:
        parts = _parse_key(key.strip())
    except ValueError:
        return False  # not a key: load_deck reports it
    if list(keys[: len(parts)]) != parts:
        return False
    value: Any = _parse_value(text.strip())
    for part in keys[len(parts) :]:
        if not isinstance(value, dict) or part not in value:
            return False
        value = value[part]
    return True


def _parse_key(key: str) -> list[str | int]:
    """`material.0.eos.gamma` or `material[0].eos.gamma` -> ['material', 0, 'eos', 'gamma']."""
    parts: list[str | int] = []
    for piece in key.split("."):
        match = re.fullmatch(r"([^\[\]]+)((?:\[\d+\])*)", piece)
        if match is None or (not parts and match[1].isdigit()):
            raise ValueError(f"bad key {key!r} (expected e.g. material[0].eos.gamma)")
        name, indices = match.groups()
        parts.append(int(name) if name.isdigit() else name)
        parts.extend(int(index) for index in re.findall(r"\d+", indices))
    return parts


def _parse_value(text: str) -> Any:
    """A TOML value (`[200, 4]`, `"sp"`, `1.4`, `true`), else the text itself as a string."""
    try:
        parsed = tomllib.loads(f"value = {text}")
    except tomllib.TOMLDecodeError:
        return text
    return parsed["value"] if parsed.keys() == {"value"} else text


def _set(raw: dict[str, Any], keys: list[str | int], value: Any) -> None:
    """Set raw[keys[0]][keys[1]]... = value, creating missing tables (not list items)."""
    node: Any = raw
    for depth, key in enumerate(keys):
        where = _format_path(keys[:depth])
        if isinstance(key, int):
            if not isinstance(node, list):
                raise ValueError(f"{where} is not a list")
            if key >= len(node):
                raise ValueError(f"{where} has {len(node)} item(s), there is no [{key}]")
        elif not isinstance(node, dict):
            raise ValueError(f"{where} is not a table")
        if depth == len(keys) - 1:
            node[key] = value
        else:
            if isinstance(node, dict) and key not in node:
                node[key] = [] if isinstance(keys[depth + 1], int) else {}
            node = node[key]


def _describe(raw: dict[str, Any], error: ErrorDetails) -> str:
    """One pydantic error as `key.path = value: reason`."""
    keys, value = _locate(raw, error["loc"])
    kind = error["type"]
    if kind == "extra_forbidden":
        return f"{_format_path(keys)}: unknown key{_suggestion(error['loc'])}"
    if kind == "missing":
        return f"{_format_path(keys)}: required key is missing"
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        keys, value = [*keys, "kind"], error.get("ctx", {}).get("tag", _MISSING)
        tags = _kinds_at(error["loc"])
        reason = f"must be one of {', '.join(repr(tag) for tag in tags)}"
    elif kind == "value_error":
        reason = error["msg"].removeprefix("Value error, ")
    else:
        reason = re.sub(r"^(Input|Tuple|List|String) should", "must", error["msg"])
        reason = reason.replace(" after validation", "").replace("an object", "a table")
    shown = "" if value is _MISSING or _has_table(value) else f" = {_format_value(value)}"
    return f"{_format_path(keys)}{shown}: {reason}"


def _locate(raw: dict[str, Any], loc: Location) -> tuple[list[str | int], Any]:
    """The deck key path of a pydantic location (union tags dropped) and the raw value there."""
    keys: list[str | int] = []
    node: Any = raw
    for part in loc:
        if isinstance(node, dict) and node.get("kind") == part:
            continue  # pydantic names the chosen union member by its tag; not a deck key
        keys.append(part)
        node = _child(node, part)
    return keys, node


def _child(node: Any, part: str | int) -> Any:
    """`node[part]` of a raw table or list, or _MISSING."""
    if isinstance(node, dict):
        return node.get(part, _MISSING)
    if isinstance(node, list) and isinstance(part, int) and part < len(node):
        return node[part]
    return _MISSING


def _models_at(loc: Location) -> list[type[BaseModel]]:
    """The model classes that may validate the table at `loc` (a pydantic location)."""
    models: list[type[BaseModel]] = [Deck]
    for part in loc:
        if isinstance(part, int):
            continue
        inner = [
            m for model in models if part in model.model_fields for m in _models_in(model, part)
        ]
        models = inner or [m for m in models if part in _kinds(m)]
    return models


def _models_in(model: type[BaseModel], field: str) -> list[type[BaseModel]]:
    """The model classes inside a field's type (through list, tuple, Optional and unions)."""
    return _models_in_type(model.model_fields[field].annotation)


def _models_in_type(annotation: Any) -> list[type[BaseModel]]:
    if get_origin(annotation) is None and isinstance(annotation, type):
        return [annotation] if issubclass(annotation, BaseModel) else []
    return [model for arg in get_args(annotation) for model in _models_in_type(arg)]


def _kinds(model: type[BaseModel]) -> tuple[str, ...]:
    """The `kind` tags of a union member model (none for other models)."""
    field = model.model_fields.get("kind")
    return get_args(field.annotation) if field else ()


def _kinds_at(loc: Location) -> list[str]:
    """All `kind` tags accepted by the union at `loc`."""
    return [tag for model in _models_at(loc) for tag in _kinds(model)]


def _suggestion(loc: Location) -> str:
    """` (did you mean 'x'?)` for an unknown key at `loc`, or '' if nothing is close."""
    known = {name for model in _models_at(loc[:-1]) for name in model.model_fields}
    close = difflib.get_close_matches(str(loc[-1]), sorted(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _format_path(keys: Sequence[str | int]) -> str:
    """['material', 0, 'eos'] -> 'material[0].eos'; [] -> 'the deck'."""
    text = "".join(f"[{key}]" if isinstance(key, int) else f".{key}" for key in keys)
    return text.removeprefix(".") or "the deck"


def _format_value(value: Any) -> str:
    """A raw deck value written as TOML would write it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_format_value(item) for item in value) + "]"
    return str(value)


def _has_table(value: Any) -> bool:
    """Whether a raw value is or contains a table (too big to echo in a message)."""
    if isinstance(value, list):
        return any(_has_table(item) for item in value)
    return isinstance(value, dict)
