"""What the command line does about its output streams and numpy's floating-point warnings.

- A reader that closes the pipe early (``ccrobot ... | head``) is not an error: the command
  ends with exit 0 and nothing more is written (:func:`stdout_closed`).
- numpy's floating-point warnings ("invalid value encountered in divide", ...) are not
  shown: a value that matters is checked and reported by the library (a status, a flag, an
  error naming it), and a warning line from inside numpy tells a user nothing
  (:func:`numpy_warnings_hidden`).
"""

from __future__ import annotations

import contextlib
import os
import select
import sys
import warnings
from collections.abc import Iterator

_NUMPY_FP = r"(invalid value|divide by zero|overflow|underflow) encountered"


@contextlib.contextmanager
def numpy_warnings_hidden() -> Iterator[None]:
    """Hide numpy's floating-point RuntimeWarnings inside the block."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=_NUMPY_FP, category=RuntimeWarning)
        yield


def stdout_closed(exc: BaseException) -> bool:
    """True when ``exc`` is a BrokenPipeError of standard output (the reader went away);
    standard output is then pointed at /dev/null so the exit flush does not fail again."""
    if not isinstance(exc, BrokenPipeError):
        return False
    try:  # a pipe whose reader is gone polls as an error (not so for a working stdout)
        p = select.poll()
        p.register(sys.stdout.fileno(), select.POLLOUT)
        if not any(ev & select.POLLERR for _, ev in p.poll(0)):
            return False  # stdout still works: the broken pipe was another one (a socket)
    except (OSError, ValueError, AttributeError):  # no poll or no real descriptor
        return False
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # pragma: no cover - no real file descriptor
        pass
    return True
