"""The command line: exit codes, messages, and that bad input never creates an output folder.

No simulation runs here: `spsim.run` is replaced by a stand-in where a test needs it.
"""

import json
import os
import signal
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest
from simulate import CONFIGS
from test_deck import BAD_DECKS, SOD, write_deck
from typer.testing import CliRunner

import spsim
from spsim.cli import app
from spsim.deck import DeckError

runner = CliRunner()


def invoke(*args: str | Path):
    return runner.invoke(app, [str(arg) for arg in args])


class FakeSimulationError(RuntimeError):
    pass


@pytest.fixture
def fake_run(monkeypatch):
    """Replace spsim.run; `calls` records execute(), `fail_with` makes a step raise."""
    fake = types.SimpleNamespace(calls=[], fail_with={})

    def prepare(deck, deck_path):
        if "prepare" in fake.fail_with:
            raise fake.fail_with["prepare"]
        return (deck, deck_path)

    def execute(simulation, out_dir, progress, checkpoint):
        assert [p.name for p in out_dir.iterdir()] == [".spsim.lock"] and checkpoint is None
        fake.calls.append((simulation, out_dir, progress))
        if "execute" in fake.fail_with:
            raise fake.fail_with["execute"]
        (out_dir / "run.json").write_text("{}")

    module = types.ModuleType("spsim.run")
    module.prepare, module.execute = prepare, execute
    module.SimulationError = FakeSimulationError
    monkeypatch.setitem(sys.modules, "spsim.run", module)
    return fake


def test_version():
    result = invoke("--version")
    assert result.exit_code == 0
    assert result.stdout.strip() == f"spsim {spsim.__version__}"


def test_python_dash_m_spsim():
    result = subprocess.run(
        [sys.executable, "-m", "spsim", "--version"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0 and result.stdout.strip() == f"spsim {spsim.__version__}"


def test_schema_is_json_with_the_top_level_keys():
    result = invoke("schema")
    assert result.exit_code == 0
    schema = json.loads(result.stdout)
    expected = {"run", "mesh", "hydro", "boundary", "material", "region", "output", "diagnostic"}
    expected.add("compare")
    assert set(schema["properties"]) == expected


def test_validate_ok(tmp_path):
    path = write_deck(tmp_path)
    result = invoke("validate", path, "--set", "mesh.cells=[100,4]")
    assert result.exit_code == 0
    assert result.stdout.strip() == (f"{path}: ok (method egak, mesh 100x4 planar, materials gas)")


def test_validate_bad_deck(tmp_path):
    path = write_deck(tmp_path, SOD.replace("gamma = 1.4", "gamma = 0.9"))
    result = invoke("validate", path)
    assert result.exit_code == 2
    assert result.stderr == f"error: {path}: material[0].eos.gamma = 0.9: must be greater than 1\n"
    assert result.stdout == ""


def test_validate_refuses_threads_this_machine_lacks(tmp_path):
    """A deck that validates runs: run.threads above NUMBA_NUM_THREADS, which run
    refuses, validate refuses too (exit 2, the same words)."""
    import numba

    path = write_deck(tmp_path)
    most = numba.config.NUMBA_NUM_THREADS
    result = invoke("validate", path, "--set", f"run.threads={most + 1}")
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr == (
        f"error: {path}: run.threads = {most + 1}: must be between 1 and {most} here "
        "(NUMBA_NUM_THREADS, by default the machine's cores)\n"
    )
    assert invoke("validate", path, "--set", f"run.threads={most}").exit_code == 0


@pytest.mark.parametrize("value", ["0", "-2", "two"])
def test_a_bad_numba_num_threads_is_bad_input(value):
    """NUMBA_NUM_THREADS, which numba reads as it loads, below 1 or not a number: exit 2
    and one line naming it, not numba's traceback."""
    command = [sys.executable, "-m", "spsim", "validate", str(CONFIGS / "sod.toml")]
    env = {**os.environ, "NUMBA_NUM_THREADS": value}
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    assert (done.returncode, done.stdout) == (2, ""), done.stderr
    assert done.stderr == (
        f"error: NUMBA_NUM_THREADS = {value!r}: must be a whole number of at least 1 "
        "(the threads the kernels may use; unset, all cores)\n"
    )


def test_validate_refuses_cells_no_region_covers_as_run_does(tmp_path):
    """A deck whose regions leave cells uncovered: validate says what run says (exit 2,
    the same line), so a deck that validates runs."""
    path = write_deck(tmp_path, SOD.replace('kind = "everywhere"', 'kind = "box", x = [0, 0.26], '
                                            "y = [0, 0.1]"))  # fmt: skip
    ran = invoke("run", path, "--out", tmp_path / "o")
    validated = invoke("validate", path)
    assert (validated.exit_code, validated.stdout) == (2, "")
    assert validated.stderr == (
        "error: sod.toml: region: cell (5, 0) at (0.275, 0.025) is 80% outside every region; "
        'add an "everywhere" region first\n'
    )
    assert (ran.exit_code, ran.stderr) == (2, validated.stderr)
    assert not (tmp_path / "o").exists()


TINY_DISC = 'shape = { kind = "circle", center = [0.2525, 0.0025], radius = 0.001 }'
RIGHT_HALF_BOX = 'shape = { kind = "box", x = [0.6, 0.8], y = [0.0, 0.1] }'


@pytest.mark.parametrize(("shape", "kind", "why"), [
    # 20 x 2 cells of 0.05: the disc lies in cell (5, 0), 0.0018 from its nearest
    # sampling point (0.0025 apart: 0.05 / 20), and holds no cell's centre
    (TINY_DISC, "circle", "it holds no cell's centre and none of the 20 x 20 points a cell "
                          "it cuts is sampled at (0.0025 x 0.0025 apart): it is too small"),
    # painted before the half plane x >= 0.5, which covers it all
    (RIGHT_HALF_BOX, "box", "the regions after it paint over all it covers"),
])  # fmt: skip
def test_a_region_that_paints_no_volume_is_bad_input(tmp_path, shape, kind, why):
    """A region whose material gets no volume anywhere on the grid, too small to paint
    a cell or wholly painted over: run and validate exit 2 naming the region (index,
    material) and why; nothing is written."""
    hot = '[[material]]\nname = "hot"\neos = { kind = "ideal_gas", gamma = 1.4 }\n\n'
    region = f'[[region]]\nmaterial = "hot"\n{shape}\nrho = 1.0\np = 10.0\n\n'
    last = SOD.rindex("[[region]]")
    text = SOD.replace("[[region]]", hot + "[[region]]", 1)
    path = write_deck(tmp_path, text[: last + len(hot)] + region + text[last + len(hot) :])
    ran = invoke("run", path, "--out", tmp_path / "o")
    validated = invoke("validate", path)
    assert (validated.exit_code, validated.stdout) == (2, "")
    assert validated.stderr.startswith(
        f"error: sod.toml: region[1] (material hot, shape {kind}) paints no volume on the "
        f"grid: {why}"
    ), validated.stderr
    assert (ran.exit_code, ran.stderr) == (2, validated.stderr)
    assert not (tmp_path / "o").exists()


def assert_bad_input(result, *texts: str) -> None:
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("error: ")
    for text in texts:
        assert text in result.stderr


@pytest.mark.parametrize(("change", "where", "reason"), BAD_DECKS)
def test_run_bad_deck_writes_nothing(tmp_path, monkeypatch, change, where, reason):
    monkeypatch.chdir(tmp_path)
    deck_out = tmp_path / "deck-out"
    text = SOD.replace(*change, 1) + f"\n[output]\ndir = {json.dumps(str(deck_out))}\n"
    path = write_deck(tmp_path, text)
    assert_bad_input(invoke("run", path, "--out", tmp_path / "o"), where, reason)
    assert_bad_input(invoke("run", path), where, reason)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sod.toml"]


@pytest.mark.parametrize(
    "overrides",
    [
        ["mesh.cells=[0,4]"],
        ["run.tend=1"],
        ['region[0].material="steel"'],
        ["material[0].eos.gamma=1"],
        ["mesh.geometry=rz", "boundary.ymin.kind=outflow"],
        ["run.method=sp"],
        ["run.method=pic", 'material[0].particles={ band = "interface" }'],
        ["region[9].rho=1"],
        ["nonsense"],
    ],
)
def test_run_bad_overrides_write_nothing(tmp_path, monkeypatch, overrides):
    monkeypatch.chdir(tmp_path)
    path = write_deck(tmp_path)
    args = [arg for override in overrides for arg in ("--set", override)]
    assert_bad_input(invoke("run", path, *args, "--out", tmp_path / "o"))
    assert_bad_input(invoke("run", path, *args))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sod.toml"]


def test_run_missing_deck(tmp_path):
    missing = tmp_path / "missing.toml"
    assert_bad_input(invoke("run", missing, "--out", tmp_path / "o"), str(missing), "cannot read")
    assert not (tmp_path / "o").exists()


def test_run_refuses_a_non_empty_folder(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    result = invoke("run", write_deck(tmp_path), "--out", out)
    assert_bad_input(result, str(out), "--out", "--overwrite")
    assert (out / "notes.txt").read_text() == "keep me"


def test_overwrite_refuses_a_folder_that_is_not_spsim_output(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    result = invoke("run", write_deck(tmp_path), "--out", out, "--overwrite")
    assert_bad_input(result, str(out), "run.json")
    assert (out / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("left", [["crash.txt"], ["run.json.tmp"], ["crash.txt", "run.json.tmp"]])
def test_overwrite_takes_what_a_run_that_died_before_its_run_json_left(tmp_path, fake_run, left):
    """A run that crashed in its set-up (its crash report) or was killed as it wrote its
    first run.json leaves no run.json: --overwrite still takes the folder, or a requeued
    batch job could never run again (--restart: tests/test_restart.py)."""
    out = tmp_path / "o"
    out.mkdir()
    for name in left:
        (out / name).write_text("")
    refused = invoke("run", write_deck(tmp_path), "--out", out)
    assert_bad_input(refused, str(out), "--overwrite")
    result = invoke("run", write_deck(tmp_path), "--out", out, "--overwrite")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [".spsim.lock", "run.json"]


def test_run_writes_into_out(tmp_path, fake_run):
    path = write_deck(tmp_path)
    result = invoke("run", path, "--out", tmp_path / "o", "--set", "run.t_end=0.1")
    assert result.exit_code == 0, result.output
    ((deck, deck_path), out_dir, progress) = fake_run.calls[0]
    assert deck.run.t_end == 0.1 and deck_path == path
    assert (out_dir, progress) == (tmp_path / "o", "auto")
    assert (tmp_path / "o" / "run.json").is_file()


def test_run_threads_sets_the_kernels_thread_count(tmp_path, fake_run, monkeypatch):
    """--threads N is run.threads: numba runs the kernels in N threads, and the
    resolved deck records it; more than NUMBA_NUM_THREADS is refused (exit 2, nothing
    written)."""
    import numba

    counts = []
    monkeypatch.setattr(numba, "set_num_threads", counts.append)
    path = write_deck(tmp_path)
    result = invoke("run", path, "--out", tmp_path / "o", "--threads", "1")
    assert result.exit_code == 0, result.output
    ((deck, _), _, _) = fake_run.calls[0]
    assert deck.run.threads == 1 and counts == [1]
    too_many = numba.config.NUMBA_NUM_THREADS + 1
    result = invoke("run", path, "--out", tmp_path / "p", "--threads", str(too_many))
    assert result.exit_code == 2
    assert f"run.threads = {too_many}: must be between 1 and" in result.output
    assert not (tmp_path / "p").exists()
    result = invoke("run", path, "--out", tmp_path / "q", "--threads", "0")
    assert result.exit_code == 2 and "run.threads" in result.output


@pytest.mark.parametrize(
    ("args", "output_dir", "expected"),
    [
        (["--out", "cli"], "from-deck", "cli"),
        ([], "from-deck", "from-deck/egak"),
        ([], None, "out/sod/egak"),
        (["--set", "run.method=sp", "--set", "material[0].particles={}"], None, "out/sod/sp"),
    ],
)
def test_output_folder_precedence(tmp_path, monkeypatch, fake_run, args, output_dir, expected):
    monkeypatch.chdir(tmp_path)
    text = SOD if output_dir is None else SOD + f'\n[output]\ndir = "{output_dir}"\n'
    result = invoke("run", write_deck(tmp_path, text), *args, "--quiet")
    assert result.exit_code == 0, result.output
    assert [(out, progress) for _, out, progress in fake_run.calls] == [(Path(expected), "quiet")]
    assert (tmp_path / expected / "run.json").is_file()


def test_overwrite_replaces_a_previous_run(tmp_path, fake_run):
    out = tmp_path / "o"
    (out / "old").mkdir(parents=True)
    (out / "run.json").write_text("{}")
    (out / "old" / "fields.h5").write_text("")
    result = invoke("run", write_deck(tmp_path), "--out", out, "--overwrite")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == [".spsim.lock", "run.json"]


def test_deck_error_from_prepare_writes_nothing(tmp_path, fake_run):
    fake_run.fail_with["prepare"] = DeckError(["sod.toml: region[0]: covers no cell"])
    result = invoke("run", write_deck(tmp_path), "--out", tmp_path / "o")
    assert_bad_input(result, "region[0]: covers no cell")
    assert not (tmp_path / "o").exists() and fake_run.calls == []


def test_failed_simulation_exits_1(tmp_path, fake_run):
    fake_run.fail_with["execute"] = FakeSimulationError("dt collapsed at t = 0.01")
    result = invoke("run", write_deck(tmp_path), "--out", tmp_path / "o")
    assert result.exit_code == 1
    assert result.stderr == "error: dt collapsed at t = 0.01\n"


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_terminated_run_exits_143_and_says_so(tmp_path, signum):
    """SIGTERM (a batch system's limit), or SIGHUP (its terminal or ssh session closed),
    stops a real run like Ctrl-C: exit 143, the output kept, run.json status
    "interrupted" naming the signal, no temporary file left."""
    out = tmp_path / "o"
    deck = CONFIGS / "paper" / "test4_converging_shell.toml"
    command = [sys.executable, "-m", "spsim", "run", str(deck), "--out", str(out), "--quiet"]
    with subprocess.Popen(command, stderr=subprocess.PIPE, text=True) as proc:
        deadline = time.monotonic() + 120
        while not (out / "history.csv").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.5)  # into the time loop
        proc.send_signal(signum)
        stderr = proc.communicate(timeout=60)[1]
    assert proc.returncode == 143, stderr
    assert stderr.strip().endswith("terminated")
    info = json.loads((out / "run.json").read_text())
    assert (info["status"], info["message"]) == ("interrupted", f"terminated ({signum.name})")
    assert (out / "fields.xdmf").exists()
    assert not list(out.rglob("*.tmp"))


def test_interrupted_run_exits_130(tmp_path, fake_run):
    fake_run.fail_with["execute"] = KeyboardInterrupt()
    result = invoke("run", write_deck(tmp_path), "--out", tmp_path / "o")
    assert result.exit_code == 130


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_stop_while_spsim_loads_is_quiet(tmp_path, signum, code):
    """Ctrl-C or SIGTERM before the run's own handlers: the exit code and one word."""
    command = [sys.executable, "-m", "spsim", "validate", str(CONFIGS / "sod.toml")]
    with subprocess.Popen(command, stderr=subprocess.PIPE, text=True) as proc:
        time.sleep(0.4)  # past the interpreter's own start, importing spsim.cli
        proc.send_signal(signum)
        stderr = proc.communicate(timeout=60)[1]
    assert proc.returncode == code, stderr
    assert stderr in ("interrupted\n", "terminated\n")


# The `spsim` console script as pip writes it, but for a Ctrl-C (SIGINT to itself) the
# moment the module named in argv[1] starts to load: before `spsim.__main__.main` runs.
CTRL_C_WHILE_LOADING = """\
import os, signal, sys

MODULE = sys.argv.pop(1)

class CtrlC:
    def find_spec(self, name, path=None, target=None):
        if name == MODULE:
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, CtrlC())
from spsim.__main__ import main
sys.exit(main())
"""


@pytest.mark.parametrize("module", ["spsim.kernel_cache", "spsim.__main__", "spsim.cli"])
def test_a_ctrl_c_while_the_command_imports_spsim_is_quiet(tmp_path, module):
    """A Ctrl-C in the command's first moments, while the package itself loads (the
    first ~0.1 s): "interrupted" and 130, no KeyboardInterrupt traceback."""
    script = tmp_path / "spsim"
    script.write_text(CTRL_C_WHILE_LOADING)
    command = [sys.executable, str(script), module, "validate", str(CONFIGS / "sod.toml")]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (130, "interrupted\n")


@pytest.mark.parametrize("argv", ["", "sys.argv = []; "])  # none: an embedded interpreter
def test_importing_spsim_leaves_the_signals_alone(argv):
    """A program that imports spsim keeps Python's own Ctrl-C (KeyboardInterrupt)."""
    code = (
        f"import signal, sys; {argv}import spsim; "
        "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.stdout == "True\n", done.stderr


def test_help_shows_flags_as_flags():
    text = invoke("run", "--help").output
    assert "--quiet " in text and "--overwrite " in text and "<bool>" not in text
    assert "--restart DIR" in text


def test_export_of_a_run_still_running_is_refused(tmp_path):
    """A live run's folder (its lock held) is not exported: its writer would race the
    export; exit 2, saying so, and nothing written."""
    import socket

    from spsim.io.folder import FolderLock

    run_dir = tmp_path / "run"
    lock = FolderLock.acquired(run_dir)
    (run_dir / "run.json").write_text(json.dumps({"status": "running"}))
    try:
        result = invoke("export", run_dir)
    finally:
        lock.release()
    assert result.exit_code == 2 and result.stdout == ""
    assert result.stderr == (
        f"error: {run_dir}: the run is still running (pid {os.getpid()} on "
        f"{socket.gethostname()}); export it when it has finished or stopped\n"
    )
    assert sorted(p.name for p in run_dir.iterdir()) == [".spsim.lock", "run.json"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run"], "missing argument 'DECK'; see spsim run --help"),
        (["run", "d.toml", "--bogus"], "no such option: --bogus (Possible options: --out); see "
         "spsim run --help"),
        (["compare", "d.toml", "--jobs", "x"], "invalid value for '--jobs': Input should be a "
         "valid integer, unable to parse string as an integer; see spsim compare --help"),
        (["status", "a", "b"], "got unexpected extra argument(s) (b); see spsim status --help"),
        (["frobnicate"], "no such command 'frobnicate'; see spsim --help"),
    ],
)  # fmt: skip
def test_a_usage_error_is_one_error_line_as_every_other(args, message):
    """A missing argument, an unknown option or command, a value of the wrong type: one
    ``error:`` line, exit 2, in the form of every other error."""
    done = subprocess.run(
        [sys.executable, "-m", "spsim", *args], capture_output=True, text=True, check=False
    )
    assert (done.returncode, done.stdout, done.stderr) == (2, "", f"error: {message}\n")


def test_status_reads_a_run_json_of_unexpected_shape(tmp_path):
    """Tables where status expects values, or values where it expects tables (a run.json
    edited by hand or by another version): it says what it can, not a traceback."""
    info = {"status": "ok", "resolved_deck": ["not", "a", "table"], "last_checkpoint": 3}
    (tmp_path / "run.json").write_text(json.dumps(info))
    result = invoke("status", tmp_path)
    assert result.exit_code == 0, result.output
    assert "t = None of None" in result.stdout
    assert "last checkpoint: None (t = None, cycle None)" in result.stdout


@pytest.mark.parametrize("command", ["status", "resume", "export", "plot"])
def test_a_run_json_that_is_not_a_table_is_bad_input(tmp_path, command):
    """A run.json that is JSON but not an object: one error line naming it, exit 2."""
    (tmp_path / "run.json").write_text("[]")
    result = invoke(command, tmp_path)
    assert (result.exit_code, result.stdout) == (2, ""), result.output
    assert result.stderr.startswith(f"error: {tmp_path}: ") and "run.json" in result.stderr
    assert result.stderr.count("\n") == 1
