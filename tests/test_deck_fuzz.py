"""A fuzz test over deck documents: every generated deck is either refused (DeckError, exit
2 with `error:` lines) or validates, builds and runs its first cycle; never anything else
(an internal error, a crash in the first cycle)."""

import copy
import math
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from spsim.deck import DeckError
from spsim.deck.load import deck_from_document
from spsim.run import run_in_memory

BASE = {
    "run": {"t_end": 0.2, "method": "egak"},
    "mesh": {"x": [0.0, 1.0], "y": [0.0, 0.5], "cells": [6, 3]},
    "material": [
        {"name": "gas", "eos": {"kind": "ideal_gas", "gamma": 1.4}, "particles": {"per_cell": 4}},
        {
            "name": "metal",
            "eos": {"kind": "mie_gruneisen", "rho0": 8.0, "c0": 4.0, "n": 3.0, "gamma": 2.0},
            "particles": {"per_cell": 1},
        },
    ],
    "region": [
        {"material": "gas", "shape": {"kind": "everywhere"}, "rho": 1.0, "p": 1.0},
        {
            "material": "metal",
            "shape": {"kind": "polygon", "points": [[0.2, 0.1], [0.6, 0.1], [0.4, 0.4]]},
            "rho": 8.0,
            "e": 0.0,
            "u": [1.0, 0.0],
        },
        {
            "material": "gas",
            "shape": {"kind": "circle", "center": [0.8, 0.25], "radius": 0.1},
            "rho": 0.1,
            "p": 0.1,
        },
    ],
    "boundary": {"xmin": {"kind": "inflow", "material": "gas", "rho": 1.0, "p": 1.0}},
    "output": {"every": 0.1},
}

# Places a mutation may touch, as key paths into BASE.
PATHS = [
    ("run", "t_end"), ("run", "method"), ("run", "cfl"), ("run", "dt_initial"),
    ("run", "dt_max"), ("run", "dt_growth"), ("run", "max_cycles"), ("mesh", "geometry"),
    ("mesh", "x"), ("mesh", "y"), ("mesh", "cells"), ("material", 0, "name"),
    ("material", 1, "name"), ("material", 0, "eos", "gamma"), ("material", 1, "eos", "rho0"),
    ("material", 1, "eos", "c0"), ("material", 1, "eos", "n"), ("material", 1, "eos", "kind"),
    ("material", 0, "particles", "per_cell"), ("material", 1, "particles", "band"),
    ("region", 0, "rho"), ("region", 0, "p"), ("region", 1, "rho"), ("region", 1, "e"),
    ("region", 1, "u"), ("region", 1, "shape", "points"), ("region", 2, "shape", "radius"),
    ("region", 2, "shape", "center"), ("region", 2, "material"), ("region", 0, "u_radial"),
    ("boundary", "xmin", "rho"), ("boundary", "xmin", "p"), ("boundary", "xmax", "kind"),
    ("boundary", "ymin", "kind"), ("output", "every"), ("output", "times"),
    ("output", "checkpoint_every"), ("hydro", "fraction_cutoff"), ("hydro", "remap_order"),
]  # fmt: skip

numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-10, max_value=10),
    st.sampled_from([0, 1, -1, 1e-300, 1e300, 2**63, 10**20, 1e-20]),
    st.integers(-(10**25), 10**25),
)
cells = st.one_of(
    st.lists(st.integers(1, 8), min_size=2, max_size=2),
    st.lists(st.sampled_from([0, 1, 10**5, 10**20, -3, 2**64]), min_size=2, max_size=2),
)
names = st.one_of(
    st.text(max_size=6), st.sampled_from(["a/b", " gas", "gas", "metal", "x\x00", "."])
)
values = st.one_of(
    numbers,
    names,
    st.booleans(),
    st.lists(numbers, max_size=3),
    st.lists(st.lists(st.floats(-1, 2), min_size=2, max_size=2), max_size=5),
    st.sampled_from(["egak", "sp", "pic", "rz", "planar", "wall", "outflow", "vacuum"]),
    st.fixed_dictionaries({"cycles": st.integers(-2, 5)}),
)


def near(value):
    """Values like ``value``: numbers scaled, lists element by element, strings kept."""
    if isinstance(value, bool | str):
        return st.just(value)
    if isinstance(value, int | float):
        return st.floats(0.25, 4.0).map(lambda scale: type(value)(value * scale) or value)
    if isinstance(value, list):
        return st.tuples(*[near(item) for item in value]).map(list)
    return st.just(value)


def base_value(path):
    node = BASE
    for key in path:
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            return None
    return node


@st.composite
def documents(draw):
    """BASE with one to three keys set to drawn values (wild, or near the base's), or
    deleted."""
    document = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        node = document
        for key in path[:-1]:
            if isinstance(node, dict):
                node = node.setdefault(key, {})
            else:
                node = node[key] if key < len(node) else {}
        if not isinstance(node, dict):
            continue
        choice = draw(st.sampled_from(["delete", "wild", "near", "near", "near"]))
        if choice == "delete" and path[-1] in node:
            del node[path[-1]]
        elif choice == "near" and base_value(path) is not None:
            node[path[-1]] = draw(near(base_value(path)))
        else:
            node[path[-1]] = draw(cells if path[-1] == "cells" else values)
    return document


RAN = {"refused": 0, "ran": 0}


@settings(
    max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
@given(documents())
def test_a_deck_is_refused_or_runs_its_first_cycle(document):
    try:
        deck = deck_from_document(document, Path("fuzz.toml"))
    except DeckError as error:
        assert error.problems and all(p.startswith("fuzz.toml: ") for p in error.problems)
        RAN["refused"] += 1
        return
    try:
        sim = run_in_memory(deck, Path("fuzz.toml"), cycles=1)
    except DeckError:  # setup's own checks (a region covering no cell): exit 2 too
        RAN["refused"] += 1
        return
    assert sim.state.cycle == 1 and math.isfinite(sim.state.time)
    RAN["ran"] += 1


def test_the_fuzz_ran_both_kinds():
    """Report (pytest -rA shows it) and check that both outcomes were explored."""
    print(f"fuzz: {RAN['refused']} decks refused, {RAN['ran']} ran their first cycle")
    assert RAN["refused"] > 50 and RAN["ran"] > 50
