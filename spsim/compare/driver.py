"""Running one deck under several methods, each as its own `spsim run` process.

Each run writes its full output into ``OUT/<method>/``; the processes inherit
the environment (so they import the same spsim) and run up to ``jobs`` at once.
"""

import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class MethodRun:
    """How one method's `spsim run` ended."""

    method: str
    folder: Path
    exit_code: int
    reason: str  # the run's last error line ('' when it succeeded)
    seconds: float  # wall time of the whole process

    @property
    def ok(self) -> bool:
        return self.exit_code == 0


def run_command(deck: Path, method: str, overrides: Sequence[str], folder: Path) -> list[str]:
    """The `spsim run` command line of one method."""
    sets = [arg for override in overrides for arg in ("--set", override)]
    return [
        sys.executable, "-m", "spsim", "run", str(deck), *sets,
        "--set", f"run.method={method}", "--out", str(folder), "--quiet",
    ]  # fmt: skip


def launcher(ranks: int) -> list[str]:
    """What starts a run on ``ranks`` MPI ranks (``spsim.mpi.mpiexec``); nothing for one."""
    if ranks == 1:
        return []
    from spsim.mpi import mpiexec

    return [mpiexec() or "mpiexec", "-n", str(ranks)]


def run_method(
    deck: Path,
    method: str,
    overrides: Sequence[str],
    out: Path,
    started_process: Callable[[subprocess.Popen], None] = lambda process: None,
    ranks: int = 1,
) -> MethodRun:
    """Run one method into ``out/<method>`` (on ``ranks`` MPI ranks); its stderr, if any,
    goes to ``out/<method>.stderr.txt``.  ``started_process`` is given the run's process."""
    folder = out / method
    started = time.perf_counter()
    command = launcher(ranks) + run_command(deck, method, overrides, folder)
    pipe = subprocess.PIPE
    with subprocess.Popen(command, stdout=pipe, stderr=pipe, text=True) as run:
        started_process(run)
        stderr = run.communicate()[1]
    seconds = time.perf_counter() - started
    if stderr:
        (out / f"{method}.stderr.txt").write_text(stderr)
    lines = [line.removeprefix("error: ") for line in stderr.splitlines() if line.strip()]
    reason = "" if run.returncode == 0 else (lines[-1] if lines else "no message")
    return MethodRun(method, folder, run.returncode, reason, seconds)


def run_methods(
    deck: Path,
    methods: Sequence[str],
    overrides: Sequence[str],
    out: Path,
    jobs: int,
    finished: Callable[[MethodRun], None] = lambda run: None,
    ranks: int = 1,
) -> dict[str, MethodRun]:
    """Run every method (up to ``jobs`` at once, each on ``ranks`` MPI ranks); ``finished``
    is called as each ends.

    Interrupted (Ctrl-C, or SIGTERM turned into an exception), the runs still going
    get SIGTERM, so each stops keeping its output, and the runs not started are not.
    """
    processes: list[subprocess.Popen] = []

    def one(method: str) -> MethodRun:
        result = run_method(deck, method, overrides, out, processes.append, ranks)
        finished(result)
        return result

    pool = ThreadPoolExecutor(max_workers=jobs)
    try:
        results = list(pool.map(one, methods))
    except BaseException:
        for process in processes:
            if process.poll() is None:
                process.terminate()
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
    return {result.method: result for result in results}
