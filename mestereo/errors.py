"""Errors in what the user gave (a file, a folder, an override): :class:`UserError`, and
:func:`user_input`, which turns a reader's error into one.

The library's layers raise :class:`UserError` for bad input they were given by a user; the apps
(:mod:`mestereo.apps.errors`) print it as one line and exit with status 2.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from hydra.errors import InstantiationException


class UserError(Exception):
    """Bad input from the user: the message names the file (or override) and the problem.

    Example:
        >>> str(UserError("left.png: no such file"))
        'left.png: no such file'
    """


def one_line(text: str) -> str:
    """Collapse a (possibly multi-line) message into one line."""
    return " ".join(str(text).split())


def describe(error: BaseException) -> str:
    """A one-line description of a reader's error, naming the file when the error knows it."""
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        return f"{error.filename}: {error.strerror}"
    return one_line(str(error)) or type(error).__name__


@contextmanager
def user_input(context: str | None = None) -> Iterator[None]:
    """Turn the errors that readers raise on bad input into a :class:`UserError`.

    Readers raise ``OSError`` (missing or unreadable files) and ``ValueError`` (corrupt files, sizes
    that do not match, calibration without the needed fields); Hydra's ``instantiate`` wraps what a
    constructor raises, so the cause is unwrapped. Use it only around code that reads what the user
    gave, so that a bug elsewhere keeps its traceback.

    Args:
        context: what was being read, put in front of the message (e.g. ``"scene 3"``).

    Example:
        >>> try:
        ...     with user_input("calib"):
        ...         raise ValueError("calib.txt: no 'baseline' field")
        ... except UserError as e:
        ...     print(e)
        calib: calib.txt: no 'baseline' field
    """
    prefix = f"{context}: " if context else ""
    try:
        yield
    except UserError:
        raise
    except InstantiationException as error:
        cause = error.__cause__
        if isinstance(cause, UserError | OSError | ValueError):
            raise UserError(prefix + describe(cause)) from error
        raise
    except (OSError, ValueError) as error:
        raise UserError(prefix + describe(error)) from error
