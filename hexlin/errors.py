"""The one exception family of hexlin, and how a bad value is shown in its messages."""

from __future__ import annotations

import os

#: Longest rendering of a bad value inside a message (a huge array is not echoed whole).
SHOWN_LIMIT = 80
#: Longest rendering of a file path in a message (cut at 80, one loses the file's name).
SHOWN_PATH_LIMIT = 1000


class ModelError(ValueError):
    """A model description (or a command-line value) is invalid.

    The message names the offending field, the bad value and what would be valid,
    for example ``strut.k: must be a finite number > 0, got -5.0``.
    """


class ModelWarning(UserWarning):
    """A description that is valid but probably not what was meant (angles in degrees,
    struts pointing away from the base); the message names the field."""


class CacheWarning(UserWarning):
    """The derivation cache on disk was not used as it stood: a damaged entry was
    rebuilt, or a cache folder others can write to was refused (the message says which)."""


def shown_path(path) -> str:
    """A file path for an error message, whole up to :data:`SHOWN_PATH_LIMIT` characters
    (its end names the file).

    Parameters
    ----------
    path : str or os.PathLike
        The path.

    Returns
    -------
    str
    """
    return shown(os.fspath(path), SHOWN_PATH_LIMIT)


def shown(value, limit: int = SHOWN_LIMIT) -> str:
    """``repr(value)`` for an error message, cut to ``limit`` characters.

    Parameters
    ----------
    value : object
        The bad value.
    limit : int
        Longest result.

    Returns
    -------
    str
    """
    if isinstance(value, (list, tuple, dict, set)) and len(value) > 1000:
        return f"<{type(value).__name__} of {len(value)} entries>"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # e.g. ints with more digits than repr allows
        text = f"<{type(value).__name__}>"
    if len(text) > limit:
        text = text[:limit - 3] + "..."
    return text
