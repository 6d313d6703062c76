"""The one error path of the command line: every failure is one line ``cashmarl: error: …`` and exit status 2.

Bad input anywhere in the library raises ``ValueError`` with a one-line message naming the bad value (or file, or
flag) and what is allowed. :func:`report` turns it — or an ``OSError`` from the file system — into the line on
stderr; a traceback is printed only with ``--debug`` or the environment variable ``CASHMARL_DEBUG=1``. Anything
else (a bug) is one line too, saying how to get the traceback, with exit status 1.

:func:`quiet_libraries` silences the log noise that JAX, orbax/absl, TensorStore and tensorboardX emit while an
operation fails (e.g. orbax logs every unreadable checkpoint file at ERROR), so the one line stays the only one.
The catalogue of handled inputs is ``docs/errors.md`` (tested by ``tests/test_bad_inputs.py``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
import traceback
import warnings

__all__ = ["DEBUG_ENV", "FALSE_WORDS", "TRUE_WORDS", "USER_ERRORS", "debug_enabled", "one_line", "quiet_libraries",
           "report"]

TRUE_WORDS = ("1", "true", "yes", "on")
FALSE_WORDS = ("0", "false", "no", "off")
"""How a cashmarl environment variable says yes or no (compared stripped and lower-cased)."""

DEBUG_ENV = "CASHMARL_DEBUG"
"""Environment variable: set to 1 (or true/yes) to print tracebacks with every error, as ``--debug`` does."""

USER_ERRORS = (ValueError, OSError, ArithmeticError)
"""Exceptions that describe bad input or the file system (one line, exit 2); anything else is a bug (exit 1)."""

_NOISY_LOGGERS = ("absl", "orbax", "jax", "jax._src", "tensorstore", "tensorboardX")


def debug_enabled(flag: bool = False) -> bool:
    """True with ``--debug`` (``flag``) or ``CASHMARL_DEBUG`` set to 1/true/yes."""
    return bool(flag) or os.environ.get(DEBUG_ENV, "").strip().lower() in TRUE_WORDS


def one_line(error: BaseException) -> str:
    """The error's message on one line (whitespace collapsed); an ``OSError`` as ``<file>: <reason>``."""
    if isinstance(error, OSError) and error.strerror:
        where = f"{error.filename}: " if error.filename is not None else ""
        return f"{where}{error.strerror}"
    message = " ".join(str(error).split())
    return message or type(error).__name__


def report(error: BaseException, *, debug: bool = False, stream=None) -> int:
    """Prints ``cashmarl: error: <one line>`` (after the traceback when debugging); returns the exit status."""
    stream = stream if stream is not None else sys.stderr
    if debug_enabled(debug):
        traceback.print_exception(type(error), error, error.__traceback__, file=stream)
    if isinstance(error, USER_ERRORS):
        print(f"cashmarl: error: {one_line(error)}", file=stream)
        return 2
    print(f"cashmarl: error: internal error ({type(error).__name__}: {one_line(error)}); rerun with --debug "
          f"(or {DEBUG_ENV}=1) for the traceback and please report it", file=stream)
    return 1


@contextlib.contextmanager
def quiet_libraries():
    """Within the block, library loggers show nothing below CRITICAL and Python warnings are ignored (unless
    debugging); the previous levels are restored afterwards."""
    if debug_enabled():
        yield
        return
    loggers = [logging.getLogger(name) for name in _NOISY_LOGGERS]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)
