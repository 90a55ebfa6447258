"""The `spsim` command line: run, resume, status, compare, validate, schema, export, plot.

Exit codes: 0 ok, 1 the simulation failed, 2 bad input (deck, options, output folder),
130 interrupted (Ctrl-C), 143 terminated (SIGTERM, e.g. a batch system's time limit, or
SIGHUP, the terminal closed).
"""

import contextlib
import json
import os
import shlex
import signal
import time
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from typer.core import TyperGroup

try:  # the copy of click that recent typer carries, else click itself
    from typer._click import exceptions as click_errors
except ImportError:
    from click import exceptions as click_errors

from spsim import __version__, stop
from spsim.deck import Deck, DeckError, deck_json_schema, load_deck, override_sets
from spsim.io.errors import OutputError
from spsim.io.folder import (
    FolderError,
    check_folder,
    claim_folder,
    live_holder,
)
from spsim.mpi import communicator, launched_rank

EXIT_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM


def _terminate(signum, frame) -> None:
    stop.request(stop.HungUp if signum == signal.SIGHUP else stop.Terminated)


def _interrupt(signum, frame) -> None:
    stop.request(KeyboardInterrupt)


def _terminate_now(signum, frame) -> NoReturn:
    raise stop.HungUp() if signum == signal.SIGHUP else stop.Terminated()


def _catch_stops(now: bool = False) -> None:
    """Ctrl-C, SIGTERM and SIGHUP (handled as SIGTERM) stop a run after its cycle
    (``spsim.stop``), or with ``now`` (compare, which waits on its runs) at once."""
    stop.clear()
    terminate = _terminate_now if now else _terminate
    signal.signal(signal.SIGTERM, terminate)
    signal.signal(signal.SIGHUP, terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler if now else _interrupt)


def _stopped(stopped: KeyboardInterrupt) -> NoReturn:
    """Exit 130 (Ctrl-C) or 143 (SIGTERM), saying which."""
    terminated = isinstance(stopped, stop.Terminated)
    if launched_rank() == 0:  # an MPI run's ranks all stop alike: rank 0 tells
        typer.echo("terminated" if terminated else "interrupted", err=True)
    raise typer.Exit(EXIT_TERMINATED if terminated else EXIT_INTERRUPTED) from None


class _UsageError(click_errors.UsageError):
    """A usage error told as every other error: one ``error:`` line."""

    def show(self, file=None) -> None:
        message = self.format_message().rstrip(".")
        where = f"; see {self.ctx.command_path} --help" if self.ctx is not None else ""
        if launched_rank() == 0:  # of an MPI run's ranks, rank 0 tells
            typer.echo(f"error: {message[:1].lower()}{message[1:]}{where}", err=True)


# click >= 8.2 shows a command's help, given no arguments, through a usage error
_HELP_SHOWN = getattr(click_errors, "NoArgsIsHelpError", ())


@contextlib.contextmanager
def _usage_errors_told_as_ours():
    try:
        yield
    except click_errors.UsageError as error:
        if isinstance(error, (_UsageError, _HELP_SHOWN)):
            raise
        raise _UsageError(error.format_message(), error.ctx) from None


class _Commands(TyperGroup):
    """spsim's commands: a usage error (a missing argument, an unknown option or command,
    a value of the wrong type) is one ``error:`` line too, exit 2."""

    def make_context(self, *args, **kwargs):
        with _usage_errors_told_as_ours():
            return super().make_context(*args, **kwargs)

    def invoke(self, ctx):
        with _usage_errors_told_as_ours():
            return super().invoke(ctx)


app = typer.Typer(
    cls=_Commands,
    help="spsim: a 2D multi-material Eulerian hydrocode driven by TOML decks.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
    rich_markup_mode=None,  # plain help: flags shown as flags, not "--quiet <bool>"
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

QuietOption = Annotated[bool, typer.Option("--quiet", help="No progress output.")]


def _fail(problems: list[str], code: int = EXIT_BAD_INPUT) -> NoReturn:
    if launched_rank() == 0:  # of an MPI run's ranks, which all fail alike, rank 0 tells
        for problem in problems:
            typer.echo(f"error: {problem}", err=True)
    raise typer.Exit(code)


def _check(deck_path: Path, overrides) -> tuple[Deck | None, list[str]]:
    """The validated deck and no problems, or None and every problem."""
    try:
        return load_deck(deck_path, overrides or ()), []
    except DeckError as error:
        return None, error.problems


def _same(a: Path, b: Path) -> bool:
    """Whether two paths name one folder (relative or absolute, through links)."""
    return Path(a).resolve() == Path(b).resolve()


def _load(deck_path: Path, overrides: list[str] | None) -> Deck:
    """The validated deck, or exit 2 with every problem."""
    deck, problems = _check(deck_path, overrides)
    if problems:
        _fail(problems)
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
    from spsim.api import threads_problem
    from spsim.setup import BadPainting, check_deck_painting

    loaded = _load(deck, overrides)
    if loaded.run.threads is not None and (problem := threads_problem(loaded.run.threads)):
        _fail([f"{deck}: {problem}"])
    try:
        check_deck_painting(loaded)
    except BadPainting as error:
        _fail(error.deck_error(deck).problems)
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
            help="Output folder (default: the deck's output.dir, else out/<deck file stem>, "
            "then /<method>).",
            show_default=False,
        ),
    ] = None,
    quiet: QuietOption = False,
    overwrite: Annotated[
        bool,
        typer.Option(
            "--overwrite", help="Replace a previous spsim output folder (not a live one)."
        ),
    ] = False,
    restart: Annotated[
        Path | None,
        typer.Option(
            "--restart",
            metavar="DIR",
            help="Continue the run whose output folder is DIR from its newest checkpoint, "
            "appending to its output (only run.t_end, run.max_cycles, run.threads, run.ranks, "
            "run.balance_every and output may differ).",
            show_default=False,
        ),
    ] = None,
    threads: Annotated[
        int | None,
        typer.Option(
            "--threads",
            metavar="N",
            help="Threads the kernels run in (run.threads; default: all cores, or "
            "NUMBA_NUM_THREADS, shared among the MPI ranks on a machine). Results do not "
            "depend on it.",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Run one simulation."""
    if threads is not None:
        overrides = [*(overrides or []), f"run.threads={threads}"]
    loaded = _load(deck, overrides)
    if restart is not None and (overwrite or (out is not None and not _same(out, restart))):
        _fail([f"--restart {restart}: continues the output in {restart}; give no --overwrite "
               "or other --out with it"])  # fmt: skip
    _simulate(loaded, deck, restart or out, quiet, overwrite, restart is not None)


@app.command()
def resume(
    folder: Annotated[
        Path,
        typer.Argument(metavar="DIR", help="The output folder of the run.", show_default=False),
    ],
    quiet: QuietOption = False,
) -> None:
    """Continue the run in DIR from its newest checkpoint, with the deck it ran."""
    from spsim.io.runinfo import read_run_json

    try:
        info = read_run_json(folder / "run.json")
        loaded = Deck.model_validate_json(json.dumps(info["resolved_deck"]), strict=True)
        deck_path = Path(info["deck"])
    except (OSError, ValueError, KeyError, TypeError) as error:
        _fail([f"{folder}: not the output folder of an spsim run (run.json: {error})"])
    _simulate(loaded, deck_path, folder, quiet, overwrite=False, restart=True)


def _or_fail(check, *args):
    """``check(*args)``, a ``FolderError`` becoming exit 2."""
    try:
        return check(*args)
    except FolderError as error:
        _fail([str(error)])


def _simulate(
    deck: Deck, deck_path: Path, out_dir: Path | None, quiet: bool, overwrite: bool, restart: bool
) -> None:
    """``spsim.api.run``, every way out an exit code."""
    from spsim import api

    try:
        communicator()  # MPI, when launched on ranks, starts here: it takes SIGHUP over,
        _catch_stops()  # so the stops are caught after it
        api.run_deck(deck, deck_path, out_dir, progress=not quiet, overwrite=overwrite,
                     restart=restart)  # fmt: skip
    except DeckError as error:
        _fail(error.problems)
    except FolderError as error:
        _fail([str(error)])
    except OutputError as error:
        _fail([str(error)], EXIT_FAILED)
    except KeyboardInterrupt as stopped:
        _stopped(stopped)
    except Exception as error:
        from spsim.run import SimulationError

        if isinstance(error, SimulationError):
            _fail([str(error)], EXIT_FAILED)
        # a bug, not bad input: say so; the traceback is kept for a report
        trace = getattr(error, "crash_report", None)
        where = f"; traceback in {trace}" if trace else ""
        _fail([f"internal error ({type(error).__name__}: {error}){where}"], EXIT_FAILED)


@app.command()
def status(
    folder: Annotated[
        Path, typer.Argument(metavar="DIR", help="An output folder.", show_default=False)
    ],
) -> None:
    """Say how the run in DIR stands: alive or dead, time reached, last snapshot and
    checkpoint."""
    from spsim.io.runinfo import read_run_json

    try:
        info = read_run_json(folder / "run.json")
    except (OSError, ValueError) as error:
        _fail([f"{folder}: no readable run.json ({error})"])
    holder = live_holder(folder)
    if holder is None:
        from spsim.io.h5file import recover_abandoned

        recover_abandoned(folder)  # an HDF5 change a run killed in mid-write left
    state = info.get("status", "?")
    if state == "running":
        alive = holder is not None
        who = f"pid {info.get('pid')} on {info.get('host')}"
        state = f"running ({who}, alive)" if alive else f"killed (was running as {who})"
    t_end = _lookup(info, "resolved_deck", "run", "t_end")
    t = info.get("t_final", info.get("t_reached"))
    lines = [f"{folder}: {state}"]
    if info.get("message"):
        lines.append(f"  message: {info['message']}")
    lines.append(f"  t = {t} of {t_end}, cycle {info.get('cycles')}")
    if info.get("last_snapshot") is not None:
        lines.append(f"  last snapshot: t = {info['last_snapshot']}")
    checkpoint = info.get("last_checkpoint")
    if checkpoint:
        path, time, cycle = (_lookup(checkpoint, key) for key in ("path", "time", "cycle"))
        lines.append(f"  last checkpoint: {path} (t = {time}, cycle {cycle})")
    typer.echo("\n".join(lines))


def _lookup(table: Any, *keys: str) -> Any:
    """table[keys[0]][keys[1]]...: None where a key is missing or a level is not a
    table (a run.json edited or written by another version)."""
    for key in keys:
        if not isinstance(table, dict):
            return None
        table = table.get(key)
    return table


METHODS = ("egak", "pic", "sp")


@app.command()
def compare(
    deck: DeckArgument,
    methods: Annotated[
        str | None,
        typer.Option(
            "--methods",
            metavar="M,M,...",
            help="Comma-separated methods to compare (default: the deck's compare.methods, "
            "else sp,pic,egak).",
            show_default=False,
        ),
    ] = None,
    overrides: SetOption = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            metavar="DIR",
            help="Output folder (default: out/compare/<deck file stem>); each method's run "
            "goes into DIR/<method>/.",
            show_default=False,
        ),
    ] = None,
    jobs: Annotated[
        int | None,
        typer.Option(
            "--jobs",
            metavar="N",
            help="Runs at once (default: one per method, at most the CPU count).",
            show_default=False,
        ),
    ] = None,
    ranks: Annotated[
        int,
        typer.Option(
            "--ranks",
            metavar="N",
            help="Run each method on N MPI ranks (mpiexec -n N).",
        ),
    ] = 1,
    quiet: QuietOption = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace a previous spsim compare folder.")
    ] = False,
) -> None:
    """Run a deck once per method and write compare.md, compare.csv and the plots."""
    from spsim.compare.problem import compare_problems

    method_sets = [o for o in overrides or [] if override_sets(o, ("run", "method"))]
    if method_sets:
        _fail([f"--set {o}: compare sets each run's method: choose them with --methods"
               for o in method_sets])  # fmt: skip
    base = _load(deck, overrides)
    chosen = _methods(methods, base)
    decks, problems = {}, []
    for method in chosen:  # every method's deck is checked before anything runs
        loaded, found = _check(deck, [*(overrides or []), f"run.method={method}"])
        problems += [problem for problem in found if problem not in problems]
        if loaded is not None:
            decks[method] = loaded
            problems += [f"{deck}: {p}" for p in compare_problems(loaded) if p not in problems]
    particle_methods = [method for method in chosen if method != "egak"]
    if particle_methods and all(material.particles is None for material in base.material):
        problems.append(
            f"{'--methods ' + methods if methods else 'the methods'} ({', '.join(chosen)}): "
            f"{' and '.join(particle_methods)} need{'s' * (len(particle_methods) == 1)} "
            "particles, which no material of the deck "
            "has: compare the grid method alone with --methods egak, or give a material a "
            "particles table"
        )
    if jobs is not None and jobs < 1:
        problems.append(f"--jobs {jobs}: must be at least 1")
    problems += [p for p in _rank_problems(ranks, decks) if p not in problems]
    if problems:
        _fail(problems)
    out_dir = out or Path("out") / "compare" / deck.stem
    command = shlex.join(
        ["spsim", "compare", str(deck), "--methods", ",".join(chosen)]
        + [arg for override in overrides or [] for arg in ("--set", override)]
        + (["--ranks", str(ranks)] if ranks > 1 else [])
        + ["--out", str(out_dir)]
    )
    _or_fail(check_folder, out_dir, overwrite, COMPARE_MARKERS)
    lock = _or_fail(claim_folder, out_dir, overwrite, COMPARE_MARKERS)
    try:
        _mark_compare_folder(out_dir, command, chosen)
    except OutputError as error:  # a full disk at the start: bad input, nothing left
        lock.abandon()
        _fail([str(error)])
    from spsim.compare.driver import run_methods
    from spsim.compare.plots import draw_plots
    from spsim.compare.report import method_row, write_csv, write_markdown
    from spsim.compare.runs import RunOutput

    def finished(result) -> None:
        if not quiet:
            state = "ok" if result.ok else f"exit {result.exit_code}: {result.reason}"
            typer.echo(f"compare: {result.method} {state} ({result.seconds:.1f} s)", err=True)

    started = time.perf_counter()
    workers = jobs or max(1, min(len(chosen), (os.cpu_count() or 1) // ranks))
    _catch_stops(now=True)
    try:  # a stop while the report is drawn, too: no tables
        results = run_methods(deck, chosen, overrides or [], out_dir, workers, finished, ranks)
        rows = [method_row(decks[method], results[method]) for method in chosen]
        finished_runs = {m: RunOutput(results[m].folder) for m in chosen if results[m].ok}
        plots = draw_plots(base, finished_runs, out_dir)
        write_csv(out_dir / "compare.csv", base, rows)
        write_markdown(out_dir / "compare.md", base, rows, command, plots)
    except KeyboardInterrupt as stopped:
        (out_dir / "compare.csv").unlink(missing_ok=True)
        _stopped(stopped)
    finally:
        lock.release()
    failed = [method for method in chosen if not results[method].ok]
    if not quiet:
        typer.echo(
            f"spsim compare: {', '.join(chosen)} in {time.perf_counter() - started:.1f} s"
            f"{'; failed: ' + ', '.join(failed) if failed else ''}; report in {out_dir}",
            err=True,
        )
    if failed:
        raise typer.Exit(EXIT_FAILED)


COMPARE_MARKER = "compare.json"  # marks a folder as compare's (for --overwrite) ...
COMPARE_MARKERS = (COMPARE_MARKER, "compare.csv")  # ... as compare.csv did before it


def _mark_compare_folder(out_dir: Path, command: str, methods: list[str]) -> None:
    """Write ``COMPARE_MARKER`` into ``out_dir``: what compare runs there, before it runs,
    so that a compare stopped before its tables leaves a folder --overwrite replaces."""
    from spsim.io.runinfo import write_run_json

    about = {"spsim_version": __version__, "command": command, "methods": methods}
    write_run_json(out_dir / COMPARE_MARKER, about)


def _rank_problems(ranks: int, decks: dict[str, Deck]) -> list[str]:
    """What keeps ``spsim compare --ranks N`` from running each method's deck on N MPI
    ranks (the checks ``mpiexec -n N spsim run`` makes, before anything runs)."""
    if ranks < 1:
        return [f"--ranks {ranks}: must be at least 1"]
    if ranks == 1:
        return []
    import importlib.util

    from spsim.mpi import mpiexec
    from spsim.mpi.block import run_problems

    problems = []
    if importlib.util.find_spec("mpi4py") is None or mpiexec() is None:
        problems.append(f'--ranks {ranks}: needs mpi4py and mpiexec: pip install -e ".[mpi]"')
    for deck in decks.values():
        problems += [f"--ranks {ranks}: {p}" for p in run_problems(deck, ranks)]
    return problems


def _methods(option: str | None, deck: Deck) -> list[str]:
    """The methods of --methods (comma-separated), else the deck's compare.methods."""
    if option is None:
        return list(deck.compare.methods) if deck.compare is not None else ["sp", "pic", "egak"]
    chosen = [name.strip() for name in option.split(",") if name.strip()]
    unknown = [name for name in chosen if name not in METHODS]
    if unknown or not chosen or len(set(chosen)) != len(chosen):
        _fail([f"--methods {option}: must be distinct methods among {', '.join(METHODS)}"])
    return chosen


FolderArgument = Annotated[
    Path,
    typer.Argument(metavar="DIR", help="The output folder of a run.", show_default=False),
]


def _result(folder: Path):
    """The run in ``folder``, or exit 2 saying why it is not one."""
    from spsim.results import ResultError, open_result

    try:
        return open_result(folder)
    except ResultError as error:
        _fail([str(error)])


@app.command()
def export(
    folder: FolderArgument,
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            metavar="FORMAT",
            help="vtu (with .pvd time series), vtk, xdmf, med or gmsh.",
        ),
    ] = "vtu",
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", metavar="OUT", help="Where (default: DIR/export/FORMAT).", show_default=False
        ),
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace a previous export in the same folder.")
    ] = False,
) -> None:
    """Write every snapshot of DIR (fields and particles) in a format meshio writes."""
    from spsim.export import check_finished, check_format, export_run
    from spsim.results import ResultError

    try:
        check_format(fmt)
        check_finished(folder)  # before reading: a live run's writer would race it
        result = _result(folder)
        written = export_run(result, fmt, out, overwrite)
    except ResultError as error:
        _fail([str(error)])
    except OSError as error:  # found writing, not bad input; nothing is left half written
        _fail([f"cannot write the export of {folder}: {error}"], EXIT_FAILED)
    files = sorted(path.name for path in written.iterdir())
    shown = ", ".join(files[:3]) + (", ..." if len(files) > 3 else "")
    typer.echo(f"{written}: {len(files)} files ({shown})")


@app.command()
def plot(
    folder: FolderArgument,
    field: Annotated[
        str, typer.Option("--field", metavar="NAME", help="The field to map.")
    ] = "density",
    time: Annotated[
        float | None,
        typer.Option(
            "--time",
            metavar="T",
            help="The snapshot nearest T (default: the last).",
            show_default=False,
        ),
    ] = None,
    particles: Annotated[
        bool, typer.Option("--particles", help="Draw the particles on the map (pic, sp).")
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", metavar="OUT", help="Where (default: DIR/plots).", show_default=False
        ),
    ] = None,
) -> None:
    """Write a PNG map of a field (particles on top if asked) and a PNG of the history."""
    from spsim.quicklook import check_map, plot_history, plot_map
    from spsim.results import ResultError

    result = _result(folder)
    out = out if out is not None else folder / "plots"
    try:
        snapshot = check_map(result, field, time, particles)
        _ = result.history, result.info  # read now: bad ones are found before drawing
        if out.exists() and not out.is_dir():
            raise ResultError(f"--out {out}: exists and is not a folder")
        out.mkdir(parents=True, exist_ok=True)
    except ResultError as error:
        _fail([str(error)])
    except OSError as error:
        _fail([f"--out {out}: cannot create the folder ({error.strerror})"])
    try:
        paths = [
            plot_map(result, out / f"{field}_t{snapshot.time:.6g}.png", field, time, particles),
            plot_history(result, out / "history.png"),
        ]
    except OSError as error:  # found writing, not bad input
        _fail([f"cannot write the plots of {folder}: {error}"], EXIT_FAILED)
    for path in paths:
        typer.echo(str(path))
