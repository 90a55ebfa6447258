"""The `spsim` command line: run, validate, schema (and, later, compare).

Exit codes: 0 ok, 1 the simulation failed, 2 bad input (deck, options, output folder).
"""

import json
import shutil
import traceback
from pathlib import Path
from typing import Annotated, NoReturn

import typer

from spsim import __version__
from spsim.deck import Deck, DeckError, check_supported, deck_json_schema, load_deck

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

app = typer.Typer(
    help="spsim: a 2D multi-material Eulerian hydrocode driven by TOML decks.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)

DeckArgument = Annotated[
    Path, typer.Argument(metavar="DECK", help="The deck, a TOML file.", show_default=False)
]
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY=VALUE",
        help="Override a deck value, e.g. --set mesh.cells=[200,4] or "
        "--set material[0].eos.gamma=1.4 (repeatable).",
        show_default=False,
    ),
]


def _fail(problems: list[str], code: int = EXIT_BAD_INPUT) -> NoReturn:
    for problem in problems:
        typer.echo(f"error: {problem}", err=True)
    raise typer.Exit(code)


def _load(deck_path: Path, overrides: list[str] | None) -> Deck:
    """The validated deck, or exit 2 with every problem (including unsupported options)."""
    try:
        deck = load_deck(deck_path, overrides or ())
    except DeckError as error:
        _fail(error.problems)
    problems = check_supported(deck)
    if problems:
        _fail([f"{deck_path}: {problem}" for problem in problems])
    return deck


def _version(value: bool) -> None:
    if value:
        typer.echo(f"spsim {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """spsim: a 2D multi-material Eulerian hydrocode driven by TOML decks."""


@app.command()
def validate(deck: DeckArgument, overrides: SetOption = None) -> None:
    """Check a deck (after --set overrides) without running it."""
    loaded = _load(deck, overrides)
    nx, ny = loaded.mesh.cells
    materials = ", ".join(material.name for material in loaded.material)
    summary = f"method {loaded.run.method}, mesh {nx}x{ny} {loaded.mesh.geometry}"
    typer.echo(f"{deck}: ok ({summary}, materials {materials})")


@app.command()
def schema() -> None:
    """Print the JSON schema of a deck."""
    typer.echo(json.dumps(deck_json_schema(), indent=2))


@app.command()
def run(
    deck: DeckArgument,
    overrides: SetOption = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            metavar="DIR",
            help="Output folder (default: the deck's output.dir, else out/<deck file stem>).",
            show_default=False,
        ),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress output.")] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace a previous spsim output folder.")
    ] = False,
) -> None:
    """Run one simulation."""
    loaded = _load(deck, overrides)
    out_dir = out or Path(loaded.output.dir or Path("out") / deck.stem)
    _check_out_dir(out_dir, overwrite)
    from spsim.run import SimulationError, execute, prepare  # the solver: loaded only to run

    try:
        simulation = prepare(loaded, deck)
        _make_out_dir(out_dir)
        execute(simulation, out_dir, "quiet" if quiet else "auto")
    except DeckError as error:
        _fail(error.problems)
    except SimulationError as error:
        _fail([str(error)], EXIT_FAILED)
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        raise typer.Exit(EXIT_INTERRUPTED) from None
    except Exception as error:  # a bug, not bad input: say so, keep the trace for a report
        trace = out_dir / "crash.txt" if out_dir.is_dir() else None
        if trace is not None:
            trace.write_text(traceback.format_exc())
        where = f"; traceback in {trace}" if trace is not None else ""
        _fail([f"internal error ({type(error).__name__}: {error}){where}"], EXIT_FAILED)


# `spsim compare DECK [--methods sp,pic,egak]` (a later issue) is registered here.


def _check_out_dir(out_dir: Path, overwrite: bool) -> None:
    """Exit 2 unless `out_dir` may be written: absent, empty, or an spsim folder to overwrite."""
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        _fail([f"output folder {out_dir} exists and is not a folder"])
    if not any(out_dir.iterdir()):
        return
    if not overwrite:
        _fail(
            [
                f"output folder {out_dir} already exists and is not empty: "
                "choose another with --out DIR, or replace it with --overwrite"
            ]
        )
    if not (out_dir / "run.json").is_file():
        _fail(
            [
                f"output folder {out_dir} does not look like an spsim output folder "
                "(no run.json): not overwriting it; choose another with --out DIR"
            ]
        )


def _make_out_dir(out_dir: Path) -> None:
    """Create `out_dir`, emptying it first (`_check_out_dir` allowed that)."""
    try:
        if out_dir.exists():
            for entry in out_dir.iterdir():
                if entry.is_dir() and not entry.is_symlink():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        _fail([f"cannot create output folder {out_dir}: {error.strerror}"])
