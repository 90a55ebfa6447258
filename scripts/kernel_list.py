"""Write spsim/kernels.json, the kernels each method's runs call and the signatures they
compile them for (``spsim.precompile`` compiles them in parallel on a first run), from
short runs of a few decks with every method on a cold cache of their own, timing each
kernel's compile (CPU seconds).  ``--check``: run the decks (on the usual cache) and exit
1, saying what differs, if the list is not what they compile.

    python scripts/kernel_list.py [--check]
"""

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SHELL = ["run.t_end=0.05", "mesh.cells=[40,40]"]
# the decks run with each method (deck, overrides): Sod's tube, the cruciform, a short
# converging shell on a small grid
RUNS = [
    ("sod.toml", []),
    ("paper/test1_cruciform.toml", []),
    ("paper/test4_converging_shell.toml", SHELL),
]
METHODS = ["egak", "pic", "sp"]


def observed(method: str) -> list[dict]:
    """The entries of kernels.json that runs of the decks with ``method`` compile, in
    the order first called: each kernel's signatures called from Python (a kernel's
    callees compile with it), whether a run's set-up calls it and the CPU seconds its
    first call took (its compile, on a cold cache)."""
    from numba.core.dispatcher import Dispatcher

    from spsim import api, precompile, run

    entries: dict[tuple, dict] = {}
    setup = [False]
    compile_for_args = Dispatcher._compile_for_args

    def recorded(dispatcher, *args, **kws):
        before, started = set(dispatcher.signatures), time.process_time()
        try:
            return compile_for_args(dispatcher, *args, **kws)
        finally:
            seconds = round(time.process_time() - started, 2)
            kernel = f"{dispatcher.py_func.__module__}.{dispatcher.py_func.__name__}"
            for signature in set(dispatcher.signatures) - before:
                spelled = [precompile.spelled(kind) for kind in signature]
                entries[(kernel, *spelled)] = {
                    "kernel": kernel, "signature": spelled, "methods": [method],
                    "setup": setup[0], "seconds": seconds,
                }  # fmt: skip

    prepare = run.prepare

    def prepared(*args, **kws):
        setup[0] = True
        try:
            return prepare(*args, **kws)
        finally:
            setup[0] = False

    Dispatcher._compile_for_args = recorded
    run.prepare = prepared
    with tempfile.TemporaryDirectory() as out:
        for deck, overrides in RUNS:
            where = Path(out) / deck.replace("/", "-")
            api.run(CONFIGS / deck, where, set=[*overrides, f"run.method={method}"])
    return list(entries.values())


def merged(cold: bool) -> list[dict]:
    """`observed` of each method, run in a process of its own (with ``cold``, on a cold
    cache of its own, nothing compiled in parallel), merged: an entry with the methods
    calling it, set-up if any's does, the most seconds."""
    entries: dict[tuple, dict] = {}
    for method in METHODS:
        env = dict(os.environ)
        if cold:
            env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="spsim-kernels-")
        command = [sys.executable, __file__, "--observe", method] + (["--cold"] if cold else [])
        done = subprocess.run(command, env=env, check=True, capture_output=True, text=True)
        for entry in json.loads(done.stdout):
            key = (entry["kernel"], *entry["signature"])
            if key not in entries:
                entries[key] = entry
                continue
            known = entries[key]
            known["methods"] += entry["methods"]
            known["setup"] |= entry["setup"]
            known["seconds"] = max(known["seconds"], entry["seconds"])
    return list(entries.values())


def main() -> int:
    if sys.argv[1:2] == ["--observe"]:
        if "--cold" in sys.argv:  # a cold cache: the compiles timed one by one
            from spsim import precompile

            precompile._compiled.update(METHODS)
        print(json.dumps(observed(sys.argv[2])))
        return 0
    if "--check" not in sys.argv:
        entries = merged(cold=True)
        text = ",\n".join(json.dumps(entry) for entry in entries)
        (ROOT / "spsim" / "kernels.json").write_text(f"[\n{text}\n]\n")
        print(f"spsim/kernels.json: {len(entries)} kernel signatures, "
              f"{sum(e['seconds'] for e in entries):.0f} s to compile one by one")  # fmt: skip
        return 0
    from spsim.precompile import KERNELS

    def key(entry):
        return entry["kernel"], tuple(entry["signature"]), tuple(entry["methods"]), entry["setup"]

    listed = {key(entry) for entry in json.loads(KERNELS.read_text())}
    compiled = {key(entry) for entry in merged(cold=False)}
    for missing in compiled - listed:
        print("not in spsim/kernels.json:", missing)
    for stale in listed - compiled:
        print("in spsim/kernels.json, not compiled:", stale)
    if listed != compiled:
        print("stale: run python scripts/kernel_list.py")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
