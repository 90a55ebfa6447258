"""Stopping a run from outside (Ctrl-C, SIGTERM) at a safe point.

A signal handler raises where the interpreter happens to be; when that is a
callback whose exceptions Python ignores (a weakref or ``__del__``, e.g.
while numba compiles), the exception is lost.  So the handler also records
the stop, and the time loop raises it again after the cycle
(``raise_if_requested``).
"""

from typing import NoReturn


class Terminated(KeyboardInterrupt):
    """SIGTERM: stopped from outside, handled as an interrupt (run.json says so)."""


_requested: list[type[KeyboardInterrupt]] = []


def request(kind: type[KeyboardInterrupt]) -> NoReturn:
    """Record a stop of ``kind`` and raise it now."""
    _requested.append(kind)
    raise kind()


def raise_if_requested() -> None:
    """Raise the first stop recorded, if any: one an ignored callback swallowed."""
    if _requested:
        raise _requested[0]()


def clear() -> None:
    """Forget recorded stops (a new run in the same process)."""
    _requested.clear()
