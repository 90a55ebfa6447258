"""A first run's kernels compiled in parallel: numba compiles one kernel at a time in a
process, so a run that finds the cache cold (``spsim.kernel_cache``) has one process per
thread it may use compile a share of the kernels its method calls (``spsim/kernels.json``,
written by scripts/kernel_list.py) into the cache, and then loads them from it.  The
compiled code is the same either way: so are the results."""

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numba
from numba.core import types

from spsim import kernel_cache

KERNELS = Path(__file__).with_name("kernels.json")

# The methods whose kernels this process compiles, or compiled, in parallel (once each).
_compiled: set[str] = set()


def spelled(kind: types.Type) -> str:
    """A kernel argument's numba type as text that `parsed` reads back."""
    if isinstance(kind, types.Array) and kind.aligned and kind.mutable:
        dims = [":"] * kind.ndim
        if kind.layout == "C":
            dims[-1] = "::1"
        elif kind.layout == "F":
            dims[0] = "::1"
        return f"{spelled(kind.dtype)}[{', '.join(dims)}]"
    if isinstance(kind, types.BaseNamedTuple):
        members = ", ".join(spelled(member) for member in kind.types)
        path = f"{kind.instance_class.__module__}.{kind.instance_class.__qualname__}"
        return f"named('{path}', {members})"
    if isinstance(kind, types.UniTuple):
        return f"UniTuple({spelled(kind.dtype)}, {kind.count})"
    if isinstance(kind, types.Boolean | types.Integer | types.Float):
        return str(kind)
    raise TypeError(f"no spelling for the kernel argument type {kind!r}")


def _named(path: str, *members: types.Type) -> types.Type:
    """The numba type of a named tuple of class ``path`` (dotted) with these members."""
    module, name = path.rsplit(".", 1)
    return types.BaseTuple.from_types(members, getattr(importlib.import_module(module), name))


def parsed(kind: str) -> types.Type:
    """The numba type that `spelled` wrote as ``kind``."""
    return eval(kind, {**vars(types), "named": _named})  # our own list: no untrusted text


def shares(method: str, count: int) -> list[list[dict]]:
    """The kernels.json entries of ``method``'s kernels in ``count`` shares of about equal
    compile time: the first (this process's) with those the run's set-up calls, which it
    compiles as it needs them; a kernel's signatures all in one share (numba's cache index
    of a kernel is one file, which two processes must not write at once)."""
    groups: dict[str, list[dict]] = {}
    for entry in json.loads(KERNELS.read_text()):
        if method in entry["methods"]:
            groups.setdefault(entry["kernel"], []).append(entry)
    split: list[list[dict]] = [[] for _ in range(count)]
    loads = [0.0] * count
    for group in sorted(groups.values(), key=lambda g: -sum(e["seconds"] for e in g)):
        least = 0 if any(e["setup"] for e in group) else loads.index(min(loads))
        split[least] += group
        loads[least] += sum(entry["seconds"] for entry in group)
    return split


def compile_share(method: str, count: int, index: int) -> None:
    """Compile (or load from the cache) share ``index`` of `shares` (method, count)."""
    for entry in shares(method, count)[index]:
        module, name = entry["kernel"].rsplit(".", 1)
        kernel = getattr(importlib.import_module(module), name)
        kernel.compile(tuple(parsed(kind) for kind in entry["signature"]))


# The share this process compiles in `finish` (method, count) and the processes
# compiling the others, from `start`.
_started: list[tuple[str, int]] = []
_children: list[subprocess.Popen] = []


def start(method: str) -> None:
    """On a cold cache (``kernel_cache.cold``), once per process and method: start one
    process per thread the run may use but one, each compiling a share of ``method``'s
    kernels into numba's cache (`finish` compiles this process's)."""
    if method in _compiled or not kernel_cache.cold(particles=method != "egak"):
        return
    _compiled.add(method)
    count = numba.get_num_threads()
    package_root = str(Path(__file__).parents[1])  # the children import this spsim
    path = os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")]))
    code = f"from spsim.precompile import compile_share; compile_share({method!r}, {count}, "
    for index in range(1, count):
        command = [sys.executable, "-c", f"{code}{index})"]
        env = {**os.environ, "PYTHONPATH": path}
        # a session of its own: a Ctrl-C stops the run, which stops them (`finish`)
        _children.append(subprocess.Popen(command, env=env, start_new_session=True))
    _started.append((method, count))


def finish() -> None:
    """Compile this process's share of what `start` started, and wait for the others (stop
    them if it is stopped)."""
    try:
        while _started:
            compile_share(*_started.pop(), 0)
    except BaseException:
        for child in _children:
            child.terminate()
        raise
    finally:
        while _children:
            _children.pop().wait()
