"""Stopping a run from outside (Ctrl-C, SIGTERM, SIGHUP) at a safe point.

A signal handler that raises does so where the interpreter happens to be:
in a callback whose exceptions Python ignores (a weakref, or llvmlite's
while numba compiles) the exception is lost, or it leaves numba's compiler
half done.  So a run's handler only records the stop (``request``), and the
time loop raises it after the cycle (``raise_if_requested``).
"""


class Terminated(KeyboardInterrupt):
    """SIGTERM: stopped from outside, handled as an interrupt (run.json says so)."""

    signal_name = "SIGTERM"


class HungUp(Terminated):
    """SIGHUP (the terminal or ssh session closed): handled as SIGTERM."""

    signal_name = "SIGHUP"


_requested: list[type[KeyboardInterrupt]] = []


def request(kind: type[KeyboardInterrupt]) -> None:
    """Record a stop of ``kind``; the time loop raises it after the cycle."""
    _requested.append(kind)


def raise_if_requested() -> None:
    """Raise the first stop recorded, if any."""
    if _requested:
        raise _requested[0]()


def clear() -> None:
    """Forget recorded stops (a new run in the same process)."""
    _requested.clear()


def pending() -> type[KeyboardInterrupt] | None:
    """The first stop recorded, if any (without raising it)."""
    return _requested[0] if _requested else None
