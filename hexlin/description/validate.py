"""Validation of numbers and vectors read from a model description."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ModelError, shown
# The numbers' validators live in hexlin.validation (every layer's); re-exported here.
from ..validation import number, parse_number  # noqa: F401


#: Bounds of the Table 2 strut fields (Sec. 2.3), in :data:`STRUT_FIELDS` order: field ->
#: ``(minimum, strict, maximum)``: a length and a stiffness > 0, CM fractions in [0, 1],
#: damping, masses and inertias >= 0. The one table that the model classes
#: (:func:`strut_value`) and the vectorised design checks (:func:`within_strut_limits`) read.
STRUT_LIMITS = {"L": (0.0, True, None), "k": (0.0, True, None), "c": (0.0, False, None),
                "eta_t": (0.0, False, 1.0), "m_t": (0.0, False, None), "I_t": (0.0, False, None),
                "eta_b": (0.0, False, 1.0), "m_b": (0.0, False, None), "I_b": (0.0, False, None)}

#: The Table 2 strut fields, in order.
STRUT_FIELDS = tuple(STRUT_LIMITS)


def strut_value(value: Any, field: str) -> float:
    """A strut field's value as a float within :data:`STRUT_LIMITS`, or a ModelError.

    Parameters
    ----------
    value : object
    field : str
        The field (``k``); the message names ``strut.<field>``.

    Returns
    -------
    float
    """
    minimum, strict, maximum = STRUT_LIMITS[field]
    return number(value, f"strut.{field}", minimum=minimum, strict=strict, maximum=maximum)


def within_strut_limits(values, field: str) -> np.ndarray:
    """Where an array of a strut field's values is within :data:`STRUT_LIMITS`.

    Parameters
    ----------
    values : array_like
    field : str

    Returns
    -------
    ndarray of bool
        False also for NaN.
    """
    minimum, strict, maximum = STRUT_LIMITS[field]
    v = np.asarray(values, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = v > minimum if strict else v >= minimum
        return ok & (v <= maximum) if maximum is not None else ok


#: What a complex array is told: hexlin's matrices and spectra inputs are real.
COMPLEX_REFUSED = ("complex (structural) damping, K0 (1 + i g) as Nastran writes it, is not "
                   "supported: give the real part and the damping separately")


def real_array(value: Any, name: str, hint: str = "") -> np.ndarray:
    """``value`` as a float array; a ModelError if it holds complex numbers.

    numpy would drop the imaginary parts with only a ``ComplexWarning`` (which the
    command lines do not show); a complex array whose imaginary parts are all zero is
    taken as its real part.

    Parameters
    ----------
    value : object
        An array or a (nested) list of numbers.
    name : str
        The field, for the message (``structure.K``).
    hint : str
        Where the damping goes instead, appended to the message (``as C, modal_damping
        or rayleigh``).

    Returns
    -------
    ndarray
        Float64. Conversion errors (not numbers) are numpy's TypeError or ValueError.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raw = None
    if raw is not None and np.iscomplexobj(raw):
        imag = np.abs(raw.imag)
        if np.any(imag != 0):
            raise ModelError(f"{name}: has complex entries (imaginary parts up to "
                             f"{np.nanmax(imag):g}); {COMPLEX_REFUSED}{hint}")
        value = raw.real
    return np.array(value, dtype=float)


def vector(value: Any, name: str, size: int = 3) -> np.ndarray:
    """Return ``value`` as a finite float vector of ``size`` entries or raise.

    Parameters
    ----------
    value : object
        A list, tuple or array of numbers.
    name : str
        The field, for the message (``links[2].pin``).
    size : int
        Number of entries required.

    Returns
    -------
    ndarray
    """
    if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple, np.ndarray)):
        raise ModelError(f"{name}: must be a list of {size} numbers, got {shown(value)}")
    if len(value) != size:
        raise ModelError(f"{name}: must be a list of {size} numbers, got {len(value)} entries")
    return np.array([number(v, f"{name}[{i}]", minimum=None) for i, v in enumerate(value)])


def known_keys(data, valid, where: str = "", what: str = "key", listed=None) -> None:
    """Raise a ModelError naming the first key of ``data`` that is not in ``valid``.

    Parameters
    ----------
    data : mapping
        The table read from a model description.
    valid : iterable of str
        Accepted keys.
    where : str
        Prefix of the field name, e.g. ``"payload"`` or ``"links[2]"``.
    what : str
        What a key is called in the message (``"key"``, ``"strut property"``, ...).
    listed : str, optional
        The text after "valid:"; default the valid keys joined by commas.
    """
    unknown = sorted(set(data) - set(valid))
    if unknown:
        prefix = f"{where}." if where else ""
        raise ModelError(f"{prefix}{unknown[0]}: unknown {what}; valid: "
                         + (listed if listed is not None else ", ".join(valid)))


def indices(value: Any, n: int, name: str) -> tuple:
    """Return ``value`` as distinct 0-based indices below ``n`` (e.g. DOF numbers) or raise.

    Parameters
    ----------
    value : object
        A list, tuple or integer array.
    n : int
        Number of items indexed.
    name : str
        The field, for the message.

    Returns
    -------
    tuple of int
    """
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        raise ModelError(f"{name}: must be a list of DOF indices, got {shown(value)}")
    out = []
    for v in value:
        if isinstance(v, np.integer):
            v = int(v)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ModelError(f"{name}: DOF indices must be integers (0-based), got {shown(v)}")
        if not 0 <= v < n:
            raise ModelError(f"{name}: DOF {v} is out of range (0-{n - 1} for {n} DOFs)")
        out.append(v)
    if len(set(out)) != len(out):
        raise ModelError(f"{name}: a DOF is listed twice in {out}")
    return tuple(out)
