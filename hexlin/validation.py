"""The number validators every layer shares: a finite number in a range, from a value or
from text, as a one-line :class:`hexlin.errors.ModelError` naming the field."""

from __future__ import annotations

import math
import re
from typing import Any

from .errors import ModelError, shown

# NumPy is imported in number(): parse_number is a command line's argument type, and the
# parser answers --help without loading NumPy.


def number(value: Any, name: str, *, minimum: float | None = 0.0, strict: bool = False,
            maximum: float | None = None, integer: bool = False,
            allow_none: bool = False) -> float:
    """Return ``value`` as a finite float or raise a ModelError naming ``name``.

    Every number hexlin reads (a description's field, a keyword argument) is checked
    here: the type (int and float, numpy's included; not bool, str or complex), finite,
    and inside its bounds.

    Parameters
    ----------
    value : object
        The value read from a description (only int and float are numbers: no strings).
    name : str
        The field, for the message (``strut.k``).
    minimum : float, optional
        Lower bound (None: none).
    strict : bool
        Whether the bound is exclusive (``> minimum``).
    maximum : float, optional
        Upper bound, inclusive (None: none).
    integer : bool
        Also a whole number (``3`` or ``3.0``), returned as an int.
    allow_none : bool
        Accept and return None (a keyword left to its automatic value).

    Returns
    -------
    float, int or None

    Examples
    --------
    >>> from hexlin.validation import number
    >>> number(2, "strut.k", strict=True)
    2.0
    >>> number(-1.0, "strut.k", strict=True)
    Traceback (most recent call last):
    ...
    hexlin.errors.ModelError: strut.k: must be a finite number > 0, got -1.0
    """
    if value is None and allow_none:
        return None
    import numpy as np

    if isinstance(value, (complex, np.complexfloating)):
        raise ModelError(f"{name}: must be a (real) number, got {shown(value)}")
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ModelError(f"{name}: must be a number, got {shown(value)}")
    try:
        x = float(value)
    except OverflowError:  # a TOML integer with hundreds of digits
        raise ModelError(f"{name}: must be a finite number, got an integer of "
                         f"{int(value).bit_length()} bits (too large for a float)") from None
    if not math.isfinite(x):
        raise ModelError(f"{name}: must be a finite number, got {shown(x)}")
    if minimum is not None:
        if strict and not x > minimum:
            raise ModelError(f"{name}: must be a finite number > {minimum:g}, got {shown(x)}")
        if not strict and not x >= minimum:
            raise ModelError(f"{name}: must be a finite number >= {minimum:g}, got {shown(x)}")
    if maximum is not None and x > maximum:
        if minimum is None:
            raise ModelError(f"{name}: must be a finite number <= {maximum:g}, got {shown(x)}")
        raise ModelError(f"{name}: must be between {minimum:g} and {maximum:g}, got {shown(x)}")
    if integer:
        if x != int(x):
            bound = "" if minimum is None else f" {'>' if strict else '>='} {minimum:g}"
            raise ModelError(f"{name}: must be a whole number{bound}, got {shown(value)}")
        return int(x)
    return x


#: A decimal number as CSV and text files write it: no ``_`` separators, no ``nan``.
_SPECIAL = ("nan", "inf", "infinity")
_DECIMAL = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


def parse_number(text: str, name: str, special: bool = False) -> float:
    """A finite number written as text (a CSV cell, a command-line value) or a ModelError.

    Stricter than ``float()``: only ASCII decimal notation (``-1.5e-3``, ``10``, ``.5``)
    with optional surrounding blanks; ``1_0``, ``nan``, ``inf``, ``0x10`` and non-ASCII
    digits are refused.

    Parameters
    ----------
    text : str
        The text read.
    name : str
        The field, for the message (``sources[0].file: asd.csv row 3, column 'Fx'``).
    special : bool
        Also return ``nan``, ``inf`` and ``-inf`` (written so) as floats, for a caller
        whose own check says what the field accepts.

    Returns
    -------
    float
    """
    stripped = text.strip() if isinstance(text, str) else None
    if special and stripped is not None and stripped.lower().lstrip("+-") in _SPECIAL:
        return float(stripped)
    if stripped is None or not _DECIMAL.fullmatch(stripped):
        raise ModelError(f"{name}: must be a number, got {shown(text)} (decimal notation, "
                         "like 1.5e-3)")
    x = float(stripped)
    if not math.isfinite(x):
        raise ModelError(f"{name}: must be a finite number, got {shown(text)}")
    return x
