"""`python -m spsim` and the `spsim` command.

Loading spsim takes a moment; a Ctrl-C or SIGTERM in it (before a command installs
its own handlers) ends the process quietly with the usual exit code, not with a
traceback.  The handlers for that are installed by ``spsim/__init__.py``'s first
lines when the process is the command (the package is imported before this module),
and again here.
"""

from spsim import _catch_early_stops


def main() -> None:
    _catch_early_stops()
    from spsim.cli import app

    app(prog_name="spsim")


if __name__ == "__main__":
    main()
