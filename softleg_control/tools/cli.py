"""What every softleg console script does with its errors and a closed stdout (no ROS).

- :func:`fail` prints the one line ``PROG: error: MESSAGE`` on stderr, the form argparse's own
  errors end with, and exits (status 2, a usage error, unless told): a refused value is
  reported without the usage text above it and without a traceback.
- :func:`command` wraps a console script's ``main``: when the reader of its stdout goes away
  (``softleg-manifold | head -2``), the script ends as Python's documentation recommends
  (``signal`` module, "Note on SIGPIPE"): stdout pointed at ``/dev/null`` so that the
  interpreter's last flush does not fail again, and status 1, Python's own on ``EPIPE``.
- :func:`progress` says on stderr what a long step is doing (``PROG: MESSAGE ...``), only when
  stderr is a terminal: a person waiting sees it, a pipe or a log stays as it was, and stdout
  (a report, JSON) is never touched.
- :func:`warn` prints ``PROG: warning: MESSAGE`` (one line) on stderr, always.
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable
from typing import NoReturn

__all__ = ['USAGE_STATUS', 'command', 'fail', 'one_line', 'progress', 'warn']

USAGE_STATUS = 2
"""Exit status of a refused command line (argparse's)."""

BROKEN_PIPE_STATUS = 1
"""Exit status when stdout's reader went away (Python's own on ``EPIPE``)."""


def one_line(message: object) -> str:
    """``message`` as text on one line (a YAML or OS error may span several)."""
    return ' '.join(str(message).split())


def fail(prog: str, message: object, status: int = USAGE_STATUS) -> NoReturn:
    """Print ``PROG: error: MESSAGE`` (one line) on stderr and exit with ``status``.

    Raises
    ------
    SystemExit
        Always, with ``status``.
    """
    print(f'{prog}: error: {one_line(message)}', file=sys.stderr, flush=True)
    raise SystemExit(status)


def progress(prog: str, message: object) -> None:
    """Print ``PROG: MESSAGE ...`` on stderr before a long step, when stderr is a terminal."""
    if sys.stderr.isatty():
        print(f'{prog}: {one_line(message)} ...', file=sys.stderr, flush=True)


def warn(prog: str, message: object) -> None:
    """Print ``PROG: warning: MESSAGE`` (one line) on stderr."""
    print(f'{prog}: warning: {one_line(message)}', file=sys.stderr, flush=True)


def command(main: Callable[..., int]) -> Callable[..., int]:
    """Decorator of a console script's ``main(argv=None) -> status`` (module docstring)."""

    @functools.wraps(main)
    def run(*args, **kwargs) -> int:
        try:
            status = main(*args, **kwargs)
            sys.stdout.flush()   # a closed pipe is found here, inside the try
        except BrokenPipeError:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return BROKEN_PIPE_STATUS
        return status

    return run
