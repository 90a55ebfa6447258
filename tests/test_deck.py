"""Deck models, TOML loading, --set overrides and error messages."""

from pathlib import Path

import pytest
from pydantic import BaseModel

from spsim.deck import DeckError, deck_json_schema, load_deck, models, override_sets
from spsim.deck.models import Deck, HalfPlane, Hydro, IdealGas, Inflow, Outflow, Wall

SOD = """\
[run]
t_end = 0.2

[mesh]
x = [0.0, 1.0]
y = [0.0, 0.1]
cells = [20, 2]

[[material]]
name = "gas"
eos = { kind = "ideal_gas", gamma = 1.4 }

[[region]]
material = "gas"
shape = { kind = "everywhere" }
rho = 1.0
p = 1.0

[[region]]
material = "gas"
shape = { kind = "half_plane", point = [0.5, 0.0], normal = [-1.0, 0.0] }
rho = 0.125
p = 0.1
"""

DESIGN_EXAMPLE = """\
[run]
title = "Paper test 2: steady shock"
method = "egak"          # "egak" | "pic" | "sp"
t_end = 10.0
cfl = 0.5

[mesh]
geometry = "planar"      # "planar" | "rz" (x = axis, y = radius)
x = [0.0, 50.0]
y = [0.0, 4.0]
cells = [100, 4]

[boundary]               # per side: wall | outflow | inflow | pressure
xmin = { kind = "inflow", material = "gas", rho = 2.0, e = 2.0, u = [2.0, 0.0] }
xmax = { kind = "outflow" }
ymin = { kind = "wall" }
ymax = { kind = "wall" }

[[material]]
name = "gas"
eos = { kind = "ideal_gas", gamma = 3.0 }
particles = { per_cell = 4 }           # used by pic / sp; absent = grid-only material

[[region]]                             # painted in order; later regions override earlier
material = "gas"
shape = { kind = "everywhere" }
rho = 1.0
e = 0.0
u = [0.0, 0.0]

[output]
dir = "out/test2"
every = 1.0                            # simulation time between snapshots
particles = true
"""

VACUUM = '[[material]]\nname = "void"\neos = { kind = "vacuum" }\n'

# (change to SOD, key path in the message, reason in the message)
BAD_DECKS = [
    (("t_end = 0.2", 't_end = "long"'), "run.t_end", "must be a valid number"),
    (("t_end = 0.2", "t_end = 0.2\ntend = 1"), "run.tend", "did you mean 't_end'?"),
    (('material = "gas"', 'material = "air"'), "region[0].material", "no such material"),
    (("rho = 1.0", "rho = -1.0"), "region[0].rho", "must be greater than or equal to 0"),
    (("gamma = 1.4", "gamma = 0.9"), "material[0].eos.gamma", "must be greater than 1"),
    (("cells = [20, 2]", "cells = [0, 2]"), "mesh.cells[0]", "greater than or equal to 1"),
    (("t_end = 0.2", "t_end = "), "line 2, column 9", "invalid TOML"),
    (("p = 1.0\n", ""), "region[0]: give e (specific internal energy) or p (pressure)", ""),
    (
        ("[[region]]", VACUUM.replace("void", "gas") + "\n[[region]]"),
        "material[1].name",
        "duplicate",
    ),
    # Decks whose models are valid but that cannot run:
    (
        ("cells = [20, 2]", "cells = [100000, 100000]"),
        "mesh.cells = [100000, 100000]: the run needs about ",
        "of memory (estimated from the cells, materials and particles), more than this machine's",
    ),
    (("cells = [20, 2]", "cells = [99999999999999999999, 2]"), "mesh.cells = [", "memory"),
    (('name = "gas"', 'name = "a/b"'), 'material[0].name = "a/b"', "must not contain '/'"),
    (('name = "gas"', 'name = "gas\\t"'), "material[0].name", "control or unprintable"),
    (
        (
            'shape = { kind = "everywhere" }',
            'shape = { kind = "polygon", points = [[0, 0], [1, 1], [1, 0], [0, 1], [0, 0.5]] }',
        ),
        "region[0].shape.points",
        "cross or touch: the polygon must be simple",
    ),  # fmt: skip
    (
        (
            'shape = { kind = "everywhere" }',
            'shape = { kind = "polygon", points = [[0, 0], [0.5, 0.05], [1, 0.1]] }',
        ),
        "region[0].shape.points",
        "encloses no area",
    ),  # fmt: skip
    (
        ("rho = 1.0\np = 1.0", "rho = 1e-300\np = 1e10"),
        "region[0].p = 10000000000.0",
        "its specific internal energy is not finite (inf) (material[0].eos, rho = 1e-300)",
    ),
    (("rho = 1.0\np = 1.0", "rho = 1.0\np = 1.0\nu = [1e200, 0]"), "region[0].p", "not finite"),
    (("x = [0.0, 1.0]", "x = [1.0, 1.0000000000000002]"), "mesh.x", "cannot be told apart"),
    (
        (
            "p = 0.1\n",
            'p = 0.1\n\n[[region]]\nmaterial = "gas"\nrho = 1.0\np = 1.0\n'
            'shape = { kind = "box", x = [2.0, 3.0], y = [0.0, 0.1] }\n',
        ),
        "region[2]: lies wholly outside the mesh (x = [0.0, 1.0], y = [0.0, 0.1])",
        "it would paint no cell",
    ),  # fmt: skip
]

# Shapes of a third region of SOD that lie wholly outside its mesh, x = [0, 1], y = [0, 0.1]
OUTSIDE_SHAPES = [
    '{ kind = "box", x = [-1.0, 0.0], y = [0.0, 0.1] }',  # touching is not overlapping
    '{ kind = "circle", center = [1.1, 0.2], radius = 0.14 }',  # its bounding box overlaps
    '{ kind = "annulus", center = [0.5, 0.0], r_inner = 0.6, r_outer = 0.7 }',  # in its hole
    '{ kind = "half_plane", point = [0.0, 0.2], normal = [0.0, -1.0] }',
    '{ kind = "polygon", points = [[1.3, -0.1], [0.95, 0.15], [1.3, 0.15]] }',  # past a corner
]
# ... and that have some of it, however little
INSIDE_SHAPES = [
    '{ kind = "box", x = [-1.0, 0.01], y = [0.0, 0.1] }',
    '{ kind = "circle", center = [1.1, 0.2], radius = 0.15 }',
    '{ kind = "annulus", center = [0.5, 0.0], r_inner = 0.5, r_outer = 0.7 }',
    '{ kind = "half_plane", point = [0.0, 0.09], normal = [0.0, -1.0] }',
    '{ kind = "polygon", points = [[1.3, -0.1], [0.9, 0.15], [1.3, 0.15]] }',
]


def write_deck(folder: Path, text: str = SOD, name: str = "sod.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def problems_of(path: Path, overrides: tuple[str, ...] = ()) -> list[str]:
    with pytest.raises(DeckError) as caught:
        load_deck(path, overrides)
    return caught.value.problems


def test_valid_deck_loads_with_defaults(tmp_path):
    deck = load_deck(write_deck(tmp_path))
    assert deck.run.t_end == 0.2
    assert (deck.run.method, deck.run.cfl, deck.run.dt_growth) == ("egak", 0.5, 1.5)
    assert deck.run.dt_initial is None and deck.run.max_cycles is None
    assert deck.mesh.geometry == "planar"
    assert deck.mesh.cells == (20, 2) and deck.mesh.x == (0.0, 1.0)
    assert deck.hydro == Hydro()
    assert deck.hydro.remap_order == 2 and deck.hydro.volume_change_limit == 0.3
    assert all(isinstance(getattr(deck.boundary, s), Wall) for s in models.SIDES)
    assert isinstance(deck.material[0].eos, IdealGas) and deck.material[0].particles is None
    assert deck.region[0].u == (0.0, 0.0) and deck.region[0].e is None
    assert isinstance(deck.region[1].shape, HalfPlane)
    assert deck.output.dir is None and deck.output.particles is True
    assert deck.output.progress_every == 5.0


def test_design_example_deck_loads(tmp_path):
    deck = load_deck(write_deck(tmp_path, DESIGN_EXAMPLE))
    assert isinstance(deck.boundary.xmin, Inflow) and deck.boundary.xmin.u == (2.0, 0.0)
    assert isinstance(deck.boundary.xmax, Outflow)
    assert deck.material[0].particles.per_cell == 4
    assert deck.material[0].particles.max_per_cell == 16
    assert deck.output.dir == "out/test2" and deck.output.every == 1.0


def test_overrides_scalars_arrays_strings_and_list_items(tmp_path):
    overrides = (
        "run.t_end=2",
        "mesh.cells=[200,4]",
        "run.method=sp",
        "material[0].particles={ per_cell = 1 }",
        'run.title="Sod, again"',
        "material.0.eos.gamma=1.6",
        "region[1].rho=0.25",
        "hydro.remap_order=1",
        'boundary.xmax={ kind = "outflow" }',
    )
    deck = load_deck(write_deck(tmp_path), overrides)
    assert deck.run.t_end == 2.0
    assert deck.mesh.cells == (200, 4)
    assert deck.run.method == "sp"
    assert deck.run.title == "Sod, again"
    assert deck.material[0].eos.gamma == 1.6
    assert deck.region[1].rho == 0.25
    assert deck.hydro.remap_order == 1
    assert isinstance(deck.boundary.xmax, Outflow)


def test_bracket_and_dot_indices_are_the_same(tmp_path):
    path = write_deck(tmp_path)
    dotted = load_deck(path, ["material.0.eos.gamma=1.2"])
    bracketed = load_deck(path, ["material[0].eos.gamma=1.2"])
    assert dotted == bracketed


def test_later_overrides_win(tmp_path):
    deck = load_deck(write_deck(tmp_path), ["run.t_end=1", "run.t_end=3"])
    assert deck.run.t_end == 3.0


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("run.t_end", "--set run.t_end: expected KEY=VALUE"),
        ("material[3].name=x", "material has 1 item(s), there is no [3]"),
        ("material.name=x", "material is not a table"),
        ("run.t_end.x=1", "run.t_end is not a table"),
        ("mesh..x=1", "bad key"),
    ],
)
def test_bad_overrides(tmp_path, override, message):
    (problem,) = problems_of(write_deck(tmp_path), (override,))
    assert message in problem


def test_override_errors_name_the_key_path(tmp_path):
    (problem,) = problems_of(write_deck(tmp_path), ("material[0].eos.gamma=0.9",))
    assert problem == "sod.toml: material[0].eos.gamma = 0.9: must be greater than 1".replace(
        "sod.toml", str(tmp_path / "sod.toml")
    )


@pytest.mark.parametrize(("change", "where", "reason"), BAD_DECKS)
def test_bad_decks_name_file_key_and_reason(tmp_path, change, where, reason):
    path = write_deck(tmp_path, SOD.replace(*change, 1))
    (problem,) = problems_of(path)
    assert problem.startswith(f"{path}: ")
    assert where in problem and reason in problem


def test_message_format(tmp_path):
    path = write_deck(tmp_path, SOD.replace("gamma = 1.4", "gamma = 0.9"))
    assert problems_of(path) == [f"{path}: material[0].eos.gamma = 0.9: must be greater than 1"]
    path = write_deck(tmp_path, SOD.replace("t_end = 0.2", "tend = 0.2"))
    assert problems_of(path) == [
        f"{path}: run.tend: unknown key (did you mean 't_end'?)",
        f"{path}: run.t_end: required key is missing",
    ]


def test_every_problem_is_reported(tmp_path):
    overrides = ("run.cfl=2", "mesh.x=[1,0]", "material[0].eos.gamma=1", "region[1].e=1")
    problems = problems_of(write_deck(tmp_path), overrides)
    assert len(problems) == 4
    for where in ("run.cfl = 2", "mesh.x = [1, 0]", "material[0].eos.gamma = 1", "region[1]:"):
        assert any(where in problem for problem in problems), (where, problems)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        (["material[0].eos.kind=idea_gas"], 'material[0].eos.kind = "idea_gas": must be one of'),
        (["region[0].shape={ radius = 1 }"], "region[0].shape.kind: must be one of 'everywhere'"),
        (
            [
                "region[0].shape.kind=shell",
                "region[0].shape.r_inner=2",
                "region[0].shape.r_outer=1",
            ],
            "region[0].shape.r_outer = 1: must be greater than r_inner (2.0)",
        ),
        (
            ['region[0].shape={ kind = "polygon", points = [[0, 0], [1, 1]] }'],
            "region[0].shape.points = [[0, 0], [1, 1]]: must have at least 3 items",
        ),
        (["region[1].shape.normal=[0,0]"], "region[1].shape.normal = [0, 0]: must not be the zero"),
        (
            ["region[1].shape.nromal=[0,1]"],
            "region[1].shape.nromal: unknown key (did you mean 'normal'",
        ),
        (["region[0].p=-1"], "region[0].p = -1: must be greater than or equal to 0"),
        (["region[0].e=1"], "region[0]: give only one of e"),
        (["region[0].p=nan"], "region[0].p = nan: must be a finite number"),
        (['region[0].p=""'], 'region[0].p = "": must be a valid number'),
        (["region[0].rho=0"], "region[0].rho = 0: must be greater than 0 (only a vacuum"),
        (
            ["region[0].u_radial=-1", "region[0].u=[1,0]"],
            "region[0].u_radial = -1: cannot be combined",
        ),
        (["mesh.geometry=rz", "mesh.y=[-1,1]"], "mesh.y[0] = -1: must be >= 0 with geometry 'rz'"),
        (["mesh.cells=[1,2,3]"], "mesh.cells = [1, 2, 3]: must have at most 2 items"),
        (["mesh.cells=[10,2.5]"], "mesh.cells[1] = 2.5: must be a valid integer"),
        (["mesh=3"], "mesh = 3: must be a table"),
        (["run.method=spx"], "run.method = \"spx\": must be 'egak', 'pic' or 'sp'"),
        (["output.particles=1"], "output.particles = 1: must be a valid boolean"),
        (["run.method=pic"], 'run.method = "pic": needs particles: give at least one material'),
        (
            ["run.method=pic", 'material[0].particles={ band = "interface" }'],
            'material[0].particles.band = "interface": near-interface particles (section 7) '
            "need run.method = 'sp'",
        ),
        (["material[0].name="], 'material[0].name = "": must have at least 1 character'),
        (
            ['boundary.xmin={ kind = "inflow", material = "air", rho = 1, e = 1 }'],
            'boundary.xmin.material = "air": no such material (materials: gas)',
        ),
        (
            ['boundary.xmin={ kind = "inflow", material = "gas", rho = 1 }'],
            "boundary.xmin: give exactly one of e",
        ),
        (["material[0].particles.per_cell=8"], "per_cell = 8: must be a perfect square"),
        (["material[0].particles.per_cell=25"], "particles.max_per_cell: must be >= per_cell (25)"),
    ],
)
def test_cross_field_and_type_checks(tmp_path, overrides, message):
    problems = problems_of(write_deck(tmp_path), tuple(overrides))
    assert any(message in problem for problem in problems), problems


def test_vacuum_regions_need_no_density_or_energy(tmp_path):
    text = SOD + VACUUM
    text += '[[region]]\nmaterial = "void"\nshape = { kind = "circle", radius = 0.1 }\nrho = 0\n'
    deck = load_deck(write_deck(tmp_path, text))
    assert deck.region[2].rho == 0.0 and deck.region[2].e is None and deck.region[2].p is None
    (problem,) = problems_of(write_deck(tmp_path, text), ("material[1].particles={}",))
    assert problem.endswith(": material[1].particles: a vacuum material has no particles")


def test_vacuum_has_no_pressure_and_does_not_flow_in(tmp_path):
    text = SOD + VACUUM
    text += '[[region]]\nmaterial = "void"\nshape = { kind = "circle", radius = 0.1 }\nrho = 0\n'
    problems = problems_of(write_deck(tmp_path, text), ("region[2].p=3",))
    assert [p.split(": ", 1)[1] for p in problems] == [
        "region[2].p = 3: must be 0 or left out for a vacuum material (it has none)"
    ]
    inflow = 'boundary.xmin={ kind = "inflow", material = "void", rho = 1, p = 0 }'
    (problem,) = problems_of(write_deck(tmp_path, text), (inflow,))
    assert problem.endswith(': boundary.xmin.material = "void": is a vacuum material: nothing '
                            "flows in (a vacuum side is an outflow)")  # fmt: skip
    assert load_deck(write_deck(tmp_path, text), ["region[2].p=0"]).region[2].p == 0.0


SOLID = (
    '[[material]]\nname = "steel"\n'
    'eos = { kind = "mie_gruneisen", rho0 = 8.0, c0 = 4.0, n = 5.0, gamma = 2.0 }\n'
    '[[region]]\nmaterial = "steel"\nshape = { kind = "circle", radius = 0.1 }\n'
    "rho = 8.0\n"
)


@pytest.mark.parametrize(
    ("state", "overrides", "message"),
    [
        ("e = 0.0", ["region[2].rho=9"], "region[2].e = 0.0: is below the cold curve of its "
         "material at rho = 9 (e_c = 0.12589"),
        ("e = 0.126", ["region[2].rho=9"], None),
        ("p = 5.0", ["region[2].rho=9"], "region[2].p = 5.0: is below the cold curve of its "
         "material at rho = 9 (P_c = 20.532): a negative thermal energy"),
        ("p = 66.0", ["region[2].rho=9"], None),
        ("e = 0.0", ["region[2].rho=7"], None),  # no tension: no cold terms below rho0
        ("e = 0.0", ["region[2].rho=7", "material[1].eos.tension=true"],
         "region[2].e = 0.0: is below the cold curve"),
        ("e = 0.0", ['boundary.xmin={ kind = "inflow", material = "steel", rho = 9, p = 1 }'],
         "boundary.xmin.p = 1: is below the cold curve of its material at rho = 9"),
    ],
)  # fmt: skip
def test_solid_states_below_the_cold_curve_are_rejected(tmp_path, state, overrides, message):
    """A Mie-Grueneisen region or inflow below its cold curve (e < e_c(rho), p < P_c(rho))
    holds a negative thermal energy; at rho = 9 (eta = 9 / 8), e_c = c0^2 / n ((eta^4 - 1)
    / 4 + 1 / eta - 1) = 0.12589 and P_c = rho0 c0^2 / n (eta^5 - 1) = 20.532."""
    path = write_deck(tmp_path, SOD + SOLID + state + "\n")
    if message is None:
        load_deck(path, list(overrides))
    else:
        problems = problems_of(path, tuple(overrides))
        assert len(problems) == 1 and message in problems[0], problems


def test_annulus_accepts_shell_alias(tmp_path):
    shell = 'region[0].shape={ kind = "shell", r_inner = 0.5, r_outer = 1.0 }'
    deck = load_deck(write_deck(tmp_path), [shell])
    assert isinstance(deck.region[0].shape, models.Annulus)
    assert deck.region[0].shape.center == (0.0, 0.0)


def test_strings_and_booleans_are_not_numbers(tmp_path):
    problems = problems_of(write_deck(tmp_path), ('run.t_end="1"', "run.cfl=true"))
    assert [p.split(": ", 1)[1] for p in problems] == [
        'run.t_end = "1": must be a valid number',
        "run.cfl = true: must be a valid number",
    ]


def test_unreadable_files(tmp_path):
    missing = tmp_path / "missing.toml"
    assert problems_of(missing) == [f"{missing}: cannot read deck: No such file or directory"]
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    assert problems_of(binary) == [f"{binary}: cannot read deck: not UTF-8 text"]
    (problem,) = problems_of(write_deck(tmp_path, "[run\nt_end = 1\n"))
    assert "invalid TOML" in problem and "line 1" in problem


@pytest.mark.parametrize("shape", OUTSIDE_SHAPES + INSIDE_SHAPES)
def test_a_region_wholly_outside_the_mesh_is_an_error(tmp_path, shape):
    region = f'\n[[region]]\nmaterial = "gas"\nshape = {shape}\nrho = 1.0\np = 1.0\n'
    path = write_deck(tmp_path, SOD + region)
    if shape in INSIDE_SHAPES:
        assert load_deck(path).region[2].rho == 1.0
        return
    assert problems_of(path) == [
        f"{path}: region[2]: lies wholly outside the mesh (x = [0.0, 1.0], y = [0.0, 0.1]): "
        "it would paint no cell"
    ]


def test_a_deck_starting_with_a_utf8_bom_reads(tmp_path):
    """Some Windows editors start a UTF-8 file with a byte order mark: it is not TOML's
    but is no reason to refuse the deck."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + SOD.encode())
    assert load_deck(path) == load_deck(write_deck(tmp_path))


def test_deck_json_schema_has_the_top_level_keys():
    schema = deck_json_schema()
    assert set(schema["properties"]) == {
        "run",
        "mesh",
        "hydro",
        "boundary",
        "material",
        "region",
        "output",
        "diagnostic",
        "compare",
    }
    assert set(schema["required"]) == {"run", "mesh", "material", "region"}
    assert schema["additionalProperties"] is False


def test_every_field_has_a_description():
    for model in deck_models():
        assert model.__doc__, model
        for name, field in model.model_fields.items():
            assert field.description, f"{model.__name__}.{name}"


def test_docs_name_every_key():
    text = (Path(__file__).parents[1] / "docs" / "decks.md").read_text()
    for model in deck_models():
        for name in model.model_fields:
            assert f"`{name}`" in text, f"docs/decks.md does not mention {model.__name__}.{name}"


def deck_models() -> list[type[BaseModel]]:
    return [
        value
        for value in vars(models).values()
        if isinstance(value, type)
        and issubclass(value, models._Model)
        and value is not models._Model
    ]


def test_models_accept_python_values():
    deck = Deck(
        run={"t_end": 1},
        mesh={"x": [0, 1], "y": [0, 1], "cells": [4, 4]},
        material=[{"name": "gas", "eos": {"kind": "ideal_gas", "gamma": 1.4}}],
        region=[{"material": "gas", "shape": {"kind": "everywhere"}, "rho": 1, "e": 1}],
    )
    assert deck.mesh.x == (0.0, 1.0) and deck.run.t_end == 1.0


@pytest.mark.parametrize("key", ["dt_max", "dt_initial"])
def test_a_time_step_bound_below_the_collapse_limit_is_named(tmp_path, key):
    """A dt bound under 1e-12 run.t_end makes every step a collapse: the deck check says
    which key, not run.t_end (which the collapse message would name)."""
    deck = write_deck(tmp_path)
    t_end = load_deck(deck).run.t_end
    (problem,) = problems_of(deck, (f"run.{key}=1e-20",))
    assert f"run.{key} = 1e-20: must be at least {1e-12 * t_end:.6g}" in problem
    assert load_deck(deck, (f"run.{key}={1e-12 * t_end}",)).run.model_dump()[key] > 0


@pytest.mark.parametrize(
    ("override", "sets"),
    [
        ("run.method=sp", True),
        (" run . method = sp", False),  # keys "run " and " method": the deck check refuses them
        ("run.method = sp", True),
        ('run={ method = "sp", t_end = 1.0 }', True),
        ("run={ t_end = 1.0 }", False),
        ("run.t_end=1.0", False),
        ("run=sp", False),
        ("mesh.cells=[10, 10]", False),
    ],
)
def test_override_sets_finds_a_key_or_a_table_holding_it(override, sets):
    assert override_sets(override, ("run", "method")) is sets
