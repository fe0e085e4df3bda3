"""Command-line output that behaves in a shell pipeline.

A command whose output is piped into ``head`` or ``grep -q`` finds its standard output closed
before it has written everything. Python then raises ``BrokenPipeError`` from the next write (or
from the interpreter's final flush) and prints a traceback. The convention of Unix tools is to
stop quietly; the shell reports the pipeline's status.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable

# 128 + SIGPIPE (13): what a shell reports for a command ended by a closed pipe.
BROKEN_PIPE_EXIT_CODE = 141


def quiet_on_broken_pipe(main: Callable[..., int]) -> Callable[..., int]:
    """Wrap a console script's ``main`` so that a closed standard output ends it quietly.

    On ``BrokenPipeError`` the standard output is pointed at ``/dev/null`` (so the interpreter's
    final flush cannot raise again) and the exit code is ``BROKEN_PIPE_EXIT_CODE``.
    """

    @functools.wraps(main)
    def wrapped(*args, **kwargs) -> int:
        try:
            code = main(*args, **kwargs)
            sys.stdout.flush()
            return code
        except BrokenPipeError:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
            return BROKEN_PIPE_EXIT_CODE

    return wrapped
