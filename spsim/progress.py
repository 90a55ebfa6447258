"""Progress of a run on stderr: a bar on a terminal, log lines otherwise, or nothing."""

import sys
import time

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from spsim import kernel_cache


class RunProgress:
    """Reports simulation time, cycle, dt and an ETA while a run goes.

    ``mode``: ``"auto"`` (bar when stderr is a terminal, else a log line every
    ``log_every`` wall seconds) or ``"quiet"``.  The ETA is extrapolated from the
    cycles after the first, which may have spent its time compiling the kernels.
    """

    def __init__(self, mode: str, t_end: float, log_every: float = 5.0, stream=None):
        self.t_end = t_end
        self.log_every = log_every
        self.stream = stream if stream is not None else sys.stderr
        self.started = time.perf_counter()
        self.last_log = self.started
        self.first = None  # (wall clock, simulation time) at the end of the first cycle
        self.bar = None
        self.quiet = mode == "quiet"
        if not self.quiet and self.stream.isatty():
            self.bar = Progress(
                TextColumn("[bold]spsim"),
                BarColumn(),
                TextColumn("{task.percentage:5.1f}%"),
                TextColumn("{task.fields[status]}"),
                TimeRemainingColumn(),
                console=Console(file=self.stream),
                transient=False,
            )
            self.task = self.bar.add_task("run", total=t_end, status="")
            self.bar.start()

    def update(self, t: float, cycle: int, dt: float) -> None:
        status = f"t={t:.6g}/{self.t_end:.6g} cycle {cycle} dt {dt:.3e}"
        if self.bar is not None:
            self.bar.update(self.task, completed=t, status=status)
            return
        now = time.perf_counter()
        if self.first is None:
            self.first = now, t
        if self.quiet or now - self.last_log < self.log_every:
            return
        self.last_log = now
        first_wall, first_t = self.first
        eta = "?"
        if t > first_t:
            eta = f"{(now - first_wall) * (self.t_end - t) / (t - first_t):.1f}s"
        print(
            f"spsim: {status} ({100 * t / self.t_end:.1f}%) wall {now - self.started:.1f}s "
            f"eta {eta}",
            file=self.stream,
            flush=True,
        )

    def compiling(self, particles: bool = False) -> None:
        """Say so before the first cycle where numba had no cached kernels when spsim was
        imported (a fresh install), or, for a run with ``particles``, none of the
        particle methods' (their first run after grid-only ones): the run then compiles
        them, for a minute or more."""
        if not self.quiet and kernel_cache.cold(particles):
            print("spsim: compiling kernels, first run only (numba caches them)",
                  file=self.stream, flush=True)  # fmt: skip

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()

    def finish(self, summary: str) -> None:
        """The closing line of a run (nothing when quiet)."""
        if not self.quiet:
            print(summary, file=self.stream, flush=True)
