"""Write docs/decks.md, the deck reference, from the deck models (spsim/deck/models.py).

The tables (every key: its type, default and meaning) come from the models' fields and
descriptions, the sections' text from their docstrings; the prose around them (units,
--set, error messages, examples) is below.  tests/test_docs.py fails when docs/decks.md
differs from what this writes: after changing a model, run

    python scripts/deck_reference.py          # rewrites docs/decks.md
    python scripts/deck_reference.py --check  # exit 1 if docs/decks.md is out of step
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import types
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from spsim.api import toml_value
from spsim.deck import models

# What the models' own validators check (spsim/deck/models.py), as the tables say it.
VALIDATORS = {
    "_increasing": "low < high",
    "_non_zero": "non-zero",
    "_perfect_square": "a perfect square",
    "_usable_name": "",  # its description says what
}

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_DECK = "configs/paper/test2_steady_shock.toml"
EXAMPLE = (ROOT / EXAMPLE_DECK).read_text(encoding="utf-8")
DOCS = ROOT / "docs" / "decks.md"

INTRO = f"""\
# Deck reference

<!-- Written by scripts/deck_reference.py from spsim/deck/models.py: edit those, not
this file (tests/test_docs.py fails when the two differ). -->

A deck is a TOML file (UTF-8, a byte order mark allowed) that describes one
simulation. `spsim validate deck.toml` checks it, `spsim run deck.toml` runs it,
and `spsim schema` prints its JSON schema, which carries the same descriptions as
the tables below (both come from `spsim/deck/models.py`). From Python,
`spsim.load_deck(path, set={{...}})` reads one ([python.md](python.md)).

**Units.** The code has no units of its own: use any consistent set. The
paper's decks use g/cm³ for density, cm for length and 10 µs for time, so
velocity is in cm/(10 µs) and specific energy in (cm/(10 µs))².

**Conventions.** Pairs such as `[x_min, x_max]` or `[u_x, u_y]` are TOML arrays
of two numbers. Wherever a float is expected an integer is fine too (`rho = 1`),
but a quoted number (`rho = "1"`) or a boolean is an error. Unknown keys are
errors, with a suggestion when a known key is close. A key whose default is
"absent" may be left out; "required" ones may not.

## Example

The paper's test 2, a steady shock, as shipped in `{EXAMPLE_DECK}`:

```toml
{EXAMPLE}```
"""

# Prose after a section's table, by the section's title.
NOTES = {
    "[boundary]": (
        "Each side is an inline table chosen by its `kind` (below), for example a free\n"
        'surface: `xmax = { kind = "pressure", p = 0.0 }`.'
    ),
    "[[region]]": (
        "For example the right half of a shock tube split at x = 0.5 is\n"
        '`{ kind = "half_plane", point = [0.5, 0.0], normal = [-1.0, 0.0] }`.'
    ),
    "`output.checkpoint_every`": (
        "A checkpoint is written after the cycle that reaches whichever comes first;\n"
        "checkpoints never change the time steps. For example\n"
        "`checkpoint_every = { minutes = 30, time = 0.1 }`."
    ),
    "[[diagnostic]]": (
        "For example the paper's test 4 asks for the largest mean density of the gas:\n\n"
        '```toml\n[[diagnostic]]\nname = "gas_mean_density"\nkind = "mean_density"\n'
        'material = "gas"\n```'
    ),
    "[compare]": (
        "The metrics each `exact` kind adds to compare.csv: `translation`: `fraction_l1`\n"
        "(Σ |β − β_exact| × cell area), `mixed_cells`, `mixed_cells_exact`; `riemann`:\n"
        "`density_l1` (of the column means over y, against exact cell averages);\n"
        "`steady_shock`: `shock_position` (where the profile crosses the mean of the two\n"
        "densities), `shock_position_exact`, `density_l1`, with `plateau` also\n"
        "`plateau_std` and `plateau_deviation`; `sedov`: `front_radius` (where the\n"
        "shell-mean density falls half-way from its peak to `density`),\n"
        "`front_radius_exact`. `density_bounds` adds `undershoot`, `overshoot`,\n"
        "`density_min`, `density_max`; `symmetry` adds `shell_spread` and `shell_std`;\n"
        "`history_max` adds `max_<column>`, `time_of_max_<column>`,\n"
        "`particles_at_max_<column>`; `history_final` adds `final_<column>`.\n\n"
        "Cell fields (for every `field` key) are `density`, `pressure`,\n"
        "`specific_internal_energy`, `sound_speed`, and with several materials `mixed`,\n"
        "`volume_fraction_<name>`, `density_<name>`, `specific_internal_energy_<name>`.\n"
        "For example (test 4):\n\n"
        '```toml\n[compare]\nhistory_max = ["gas_mean_density"]\n\n[compare.plot]\n'
        'map = { field = "density", time = 0.368, particles = true, x = [0.0, 0.5], '
        'y = [0.0, 0.5] }\nhistory = ["gas_mean_density", "particles"]\n```'
    ),
}

OUTRO = """\
## Overriding values: `--set`

`spsim run` and `spsim validate` take `--set KEY=VALUE`, repeatable, applied in
order to the deck before it is checked:

```sh
spsim run sod.toml --set mesh.cells=[200,4] --set run.method=sp
spsim run sod.toml --set material[0].eos.gamma=1.4   # or material.0.eos.gamma=1.4
spsim run sod.toml --set 'boundary.xmax={ kind = "outflow" }'
```

`KEY` is a dotted path; items of `[[material]]` and `[[region]]` are picked by
index, as `material[0]` or `material.0`. Missing tables are created
(`--set hydro.remap_order=1` works without a `[hydro]` table), list items are
not. `VALUE` is a TOML value (`1.4`, `[200, 4]`, `true`, `"sp"`, an inline
table); anything that is not valid TOML is taken as a string, so
`run.method=sp` works. In Python, `spsim.load_deck(path, set={"mesh.cells": [200, 4]})`
takes Python values.

## Error messages

Every problem in a deck is reported, one line each, in the form

```
FILE: KEY.PATH = VALUE: REASON
```

for example `sod.toml: material[0].eos.gamma = 0.9: must be greater than 1` or
`sod.toml: run.tend: unknown key (did you mean 't_end'?)` (the value is left
out when there is none to show). `spsim run` and `spsim validate` print them
prefixed with `error: ` and exit with code 2; `spsim.load_deck` raises them as
one `spsim.DeckError` whose `problems` are the lines.

## Output folder

`spsim run` writes into `--out DIR`, else `<output.dir>/<method>`, else
`out/<deck file stem>/<method>`, relative to the current directory: a second
method tried on a deck (`--set run.method=sp`) gets its own folder beside the
first, as `spsim compare` lays them out. A folder that exists and is not empty
is an error (exit 2) unless `--overwrite` is given, and `--overwrite` only
replaces a previous spsim output folder (one that holds `run.json`) whose run is
not alive. A bad deck leaves the folder as it was (a folder the run created is
removed again).

## Checks that a deck can run

Beyond its keys and values, a deck that validates must be able to run: `spsim
validate` and `spsim run` refuse (exit 2) a mesh whose arrays would not fit in
memory (`mesh.cells = [100000, 100000]: the run needs about 4.64 TB of memory
(estimated from the cells, materials and particles), more than this machine's
25.3 GB`; the machine's figure is its physical memory or the process's cgroup
limit), a mesh whose cells cannot be told apart at float precision, a region
that lies wholly outside the mesh (`region[2]: lies wholly outside the mesh (x =
[0.0, 1.0], y = [0.0, 0.1]): it would paint no cell`), regions that leave some of
a cell uncovered (`sod.toml: region: cell (5, 0) at (0.275, 0.025) is 80% outside
every region; add an "everywhere" region first`), a region that paints no volume
anywhere on the grid, too small for the cells' sampling points or painted over by
the regions after it (`sod.toml: region[1] (material hot, shape circle) paints no
volume on the grid: it holds no cell's centre and none of the 20 x 20 points a
cell it cuts is sampled at (0.0025 x 0.0025 apart): ...`; on MPI ranks, of the
whole grid), a region or inflow whose state
gives a non-finite specific energy, pressure, sound speed or energy per volume
under its material's EOS (`region[0].p = 10000000000.0: its specific internal
energy is not finite (inf) (material[0].eos, rho = 1e-300)`), and (at `run`) a
first time step below the collapse limit 1e-12 `run.t_end`.
"""


def _number(value: Any) -> str:
    return toml_value(value)


def _constraints(metadata: list) -> list[str]:
    """Constraints of a field as text: '> 0', '≤ 1', 'low < high', ..."""
    found = []
    for item in metadata:
        if isinstance(item, annotated_types.Gt):
            found.append(f"> {_number(item.gt)}")
        elif isinstance(item, annotated_types.Ge):
            found.append(f"≥ {_number(item.ge)}")
        elif isinstance(item, annotated_types.Lt):
            found.append(f"< {_number(item.lt)}")
        elif isinstance(item, annotated_types.Le):
            found.append(f"≤ {_number(item.le)}")
        elif isinstance(item, annotated_types.MinLen):
            found.append("non-empty" if item.min_length == 1 else f"at least {item.min_length}")
        elif getattr(item, "pattern", None):
            found.append(f"matching `{item.pattern}`")
        elif hasattr(item, "func"):
            text = VALIDATORS.get(item.func.__name__)
            if text is None:
                raise ValueError(f"no text for validator {item.func.__name__}: add to VALIDATORS")
            found += [text] if text else []
    return found


def _members(annotation: Any) -> list[Any]:
    """The members of a union but None (an Optional's absence is its default)."""
    if get_origin(annotation) in (Union, types.UnionType):
        return [arg for arg in get_args(annotation) if arg is not type(None)]
    return [annotation]


def type_text(annotation: Any, metadata: list | None = None) -> str:
    """A field's type as the tables write it."""
    constraints = _constraints(metadata or [])
    members = _members(annotation)
    if len(members) > 1:
        if all(isinstance(m, type) and issubclass(m, BaseModel) for m in members):
            return "table chosen by its `kind` (below)"
        return " \\| ".join(type_text(member) for member in members)
    (annotation,) = members
    origin, args = get_origin(annotation), get_args(annotation)
    if origin is Annotated:
        inner = [a.metadata for a in args[1:] if isinstance(a, FieldInfo)]
        extra = [a for a in args[1:] if not isinstance(a, FieldInfo)]
        return type_text(args[0], [*(m for ms in inner for m in ms), *extra, *(metadata or [])])
    if origin is Literal:
        text = " \\| ".join(f"`{json.dumps(arg)}`" for arg in args)
    elif origin is tuple:
        text = "[" + ", ".join(type_text(arg) for arg in args) + "]"
    elif origin is list:
        inner = type_text(args[0])
        text = "tables (below)" if inner == "table (below)" else f"list of {inner}"
    elif isinstance(annotation, type) and issubclass(annotation, BaseModel):
        text = "table (below)"
    else:
        names = {bool: "boolean", int: "integer", float: "float", str: "string"}
        text = names[annotation]
        if constraints and constraints[0][0] in "<>≤≥":  # float > 0
            return " ".join([text, ", ".join(constraints)])
    return ", ".join([text, *constraints])


def default_text(field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    value = field.default_factory() if field.default_factory else field.default
    if value is None or value is PydanticUndefined:
        return "absent"
    if isinstance(value, BaseModel):
        if "kind" in type(value).model_fields:  # a union member: the one chosen
            return f"`{toml_value(value.model_dump())}`"
        return "its defaults"
    return f"`{toml_value(value)}`"


def _models(annotation: Any) -> list[type[BaseModel]]:
    """The deck models a field holds (through list, Optional, Annotated and unions)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [model for arg in get_args(annotation) for model in _models(arg)]


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _paragraph(model: type[BaseModel]) -> str:
    return " ".join(inspect.cleandoc(model.__doc__ or "").split())


def table(model: type[BaseModel], member: bool = False) -> list[str]:
    """The keys of ``model``; of a union ``member``, but its ``kind`` (in the title)."""
    rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
    for name, field in model.model_fields.items():
        if name == "kind" and member:
            continue
        kind = type_text(field.annotation, field.metadata)
        meaning = _cell(field.description or "")
        rows.append(f"| `{name}` | {kind} | {default_text(field)} | {meaning} |")
    return rows


def _kinds(model: type[BaseModel]) -> tuple[str, ...]:
    field = model.model_fields.get("kind")
    return get_args(field.annotation) if field is not None else ()


def document(
    model, title: str, path: str, level: int, lines: list[str], seen: set, member: bool = False
) -> None:
    """A section for ``model`` (the table at TOML ``path``; ``member`` of a union), then
    one for each table inside it that no section covers yet."""
    seen.add(model)
    lines += ["#" * level + " " + title, "", _paragraph(model), ""]
    rows = table(model, member)
    lines += [*rows, ""] if len(rows) > 2 else ["No other keys.", ""]
    if title in NOTES:
        lines += [NOTES[title], ""]
    children: dict[tuple, list[str]] = {}
    for name, field in model.model_fields.items():
        inner = tuple(m for m in _models(field.annotation) if m not in seen)
        if inner:
            children.setdefault(inner, []).append(name)
    for inner, names in children.items():
        where = f"{path}.{names[0]}" if len(names) == 1 else f"{path}.*"
        union = len(inner) > 1
        for child in inner:
            if child in seen:
                continue
            heading = f"`{where}`"
            if union:
                tags = " or ".join(f"`kind = {json.dumps(k)}`" for k in _kinds(child))
                heading += f" with {tags}"
            document(child, heading, where, level + 1, lines, seen, union)


def render() -> str:
    lines = [INTRO, "## The top-level keys", ""]
    lines += [*table(models.Deck), ""]
    seen: set = {models.Deck}
    for name, field in models.Deck.model_fields.items():
        (model,) = _models(field.annotation)
        array = get_origin(_members(field.annotation)[0]) is list
        title = f"[[{name}]]" if array else f"[{name}]"
        document(model, title, name, 2, lines, seen)
    lines.append(OUTRO)
    return "\n".join(lines).rstrip() + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only check docs/decks.md")
    args = parser.parse_args()
    text = render()
    if args.check:
        if DOCS.read_text(encoding="utf-8") != text:
            sys.exit(f"{DOCS} is out of step with the deck models: run {sys.argv[0]}")
        return
    DOCS.write_text(text, encoding="utf-8")
    print(f"wrote {DOCS}")


if __name__ == "__main__":
    main()
