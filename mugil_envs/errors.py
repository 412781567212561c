"""One-line errors for the command lines: a user's mistake prints its message, a bug its traceback.

Every ``python -m ...`` entry point of the project runs its ``main`` through :func:`run_main`.
The exceptions a wrong option, value or path raises (:data:`USER_ERRORS`: ``ValueError`` and its
subclasses such as ``DemoFileError``, missing or existing files, a refused connection) print as
``<prog>: error: <message>`` and exit with status 2, as argparse's own errors do; ``--debug``
shows the traceback instead. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

__all__ = ["USER_ERRORS", "add_debug_option", "run_main"]

USER_ERRORS = (ValueError, FileNotFoundError, FileExistsError, NotADirectoryError, IsADirectoryError, ConnectionError)
"""What a user's mistake raises (an unknown suite, agent or task id, a missing checkpoint, a dead server)."""


def add_debug_option(parser) -> None:
    """List ``--debug`` in ``parser``'s help (:func:`run_main` reads it before the parser does)."""
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error instead of one line")


def run_main(main: Callable[[list[str]], int | None], prog: str, argv: Sequence[str] | None = None) -> int:
    """``main(argv)`` with :data:`USER_ERRORS` as one line on stderr and exit status 2 (unless ``--debug``)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    if debug:
        argv.remove("--debug")
    try:
        return int(main(argv) or 0)
    except USER_ERRORS as error:
        if debug:
            raise
        message = " ".join(str(error).split()) or type(error).__name__
        print(f"{prog}: error: {message} (--debug: the traceback)", file=sys.stderr)
        return 2
