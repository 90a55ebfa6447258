"""`python -m spsim` and the `spsim` command.

Loading spsim takes a moment; a Ctrl-C or SIGTERM in it (before a command installs
its own handlers) ends the process quietly with the usual exit code, not with a
traceback.
"""

import os
import signal
import sys


def _stopped_early(signum, frame) -> None:
    print("terminated" if signum == signal.SIGTERM else "interrupted", file=sys.stderr)
    os._exit(128 + signum)  # nothing is written yet: no clean-up to run


def main() -> None:
    signal.signal(signal.SIGINT, _stopped_early)
    signal.signal(signal.SIGTERM, _stopped_early)
    from spsim.cli import app

    app(prog_name="spsim")


if __name__ == "__main__":
    main()
