"""The bipod's parameters: names, units, admissible ranges and their validation.

The names are :mod:`hexlin.symbolic.bipod_names`' (light, for the command line); the
closed forms (:mod:`hexlin.symbolic.bipod`) take their values through
:func:`check_parameters`. No SymPy here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..errors import ModelError, shown
from .bipod_names import PARAMETERS
from .bipod_names import UNITS as _UNITS

#: Admissible ranges ``(low, high, low_strict)`` of every parameter.
_RANGES = {"L": (0.0, math.inf, True), "k": (0.0, math.inf, True), "c": (0.0, math.inf, False),
           "eta_t": (0.0, 1.0, False), "m_t": (0.0, math.inf, False),
           "I_t": (0.0, math.inf, False), "eta_b": (0.0, 1.0, False),
           "m_b": (0.0, math.inf, False), "I_b": (0.0, math.inf, False),
           "m_p": (0.0, math.inf, True)}


def unit(name: str) -> str:
    """SI unit of parameter ``name`` (``-`` for the dimensionless eta).

    Parameters
    ----------
    name : str
        One of :data:`PARAMETERS`.

    Returns
    -------
    str
    """
    return _UNITS[_check_name(name)]


def _check_name(name) -> str:
    if not isinstance(name, str) or name not in PARAMETERS:
        raise ModelError(f"parameter: unknown bipod parameter {shown(name)}; valid: "
                         + ", ".join(PARAMETERS))
    return name


def _range_text(name: str) -> str:
    low, high, strict = _RANGES[name]
    if math.isinf(high):
        return f"a finite number {'>' if strict else '>='} {low:g}"
    return f"a number between {low:g} and {high:g}"


def _in_range(name: str, x: float) -> bool:
    low, high, strict = _RANGES[name]
    return math.isfinite(x) and (x > low if strict else x >= low) and x <= high


def check_value(name: str, value) -> float:
    """Validate one parameter value: a real number in the parameter's range.

    Parameters
    ----------
    name : str
        One of :data:`PARAMETERS`.
    value : float
        The value to check.

    Returns
    -------
    float

    Raises
    ------
    ModelError
        Naming the parameter, the bad value and the valid range.
    """
    name = _check_name(name)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                          np.floating)):
        raise ModelError(f"{name}: must be a number, got {shown(value)}")
    x = float(value)
    if not _in_range(name, x):
        raise ModelError(f"{name}: must be {_range_text(name)}, got {shown(x)}")
    return x


def check_parameters(values: Mapping, required=PARAMETERS) -> dict:
    """Validate a mapping of bipod parameters.

    Parameters
    ----------
    values : mapping
        Parameter name -> number. Names must be in :data:`PARAMETERS`.
    required : sequence of str
        Names that must be present.

    Returns
    -------
    dict
        ``{name: float}`` in :data:`PARAMETERS` order.
    """
    if not isinstance(values, Mapping):
        raise ModelError(f"parameters: must be a mapping of names to numbers, got {shown(values)}")
    for name in values:
        _check_name(name)
    for name in required:
        if name not in values:
            raise ModelError(f"{name}: missing (required bipod parameter)")
    return {name: check_value(name, values[name]) for name in PARAMETERS if name in values}


def parameters_from_strut(strut, m_p: float) -> dict:
    """Bipod parameters from a :class:`hexlin.description.model.Strut` and the payload mass.

    Parameters
    ----------
    strut : Strut
        Both struts' properties.
    m_p : float
        Payload mass (kg).

    Returns
    -------
    dict
    """
    return check_parameters({**strut.to_dict(), "m_p": m_p})


def parameter_list(values: Mapping) -> list:
    """The positional arguments of the lambdified closed forms, checked.

    Parameters
    ----------
    values : mapping
        Parameter name -> number, every one of :data:`PARAMETERS`.

    Returns
    -------
    list of float
        The values in :data:`PARAMETERS` order.
    """
    values = check_parameters(values)
    return [values[name] for name in PARAMETERS]
