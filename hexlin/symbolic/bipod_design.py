"""Designing the bipod: where the shear path dominates, and lambda = 0 (Sec. 2.3).

:func:`shear_dominance_frequency` (the frequency above which the shear reaction exceeds
the massless bipod's whole force) and :func:`solve_lambda_zero` (one parameter solved
for so that the shear plateau vanishes), on the closed forms of
:mod:`hexlin.symbolic.bipod_derivation`.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import sympy as sp

from ..errors import ModelError
from .bipod_derivation import _lambdify, coefficients, derive, numeric, symbols
from .bipod_names import DESIGN_PARAMETERS, PARAMETERS
from .bipod_parameters import (_check_name, _in_range, _range_text, check_parameters,
                               parameter_list, parameters_from_strut)  # noqa: F401 (doctest)

# ------------------------------------------------------------------ shear dominance

@functools.lru_cache(maxsize=None)
def _dominance_polynomial() -> SimpleNamespace:
    """``|TF_shear|^2 - |TF_ideal|^2`` times both denominators, as a polynomial in w.

    ``w = omega^2``; ``c_ideal`` is the damping of the massless idealisation.
    """
    p = symbols()
    c_ideal = sp.Symbol("c_ideal", nonnegative=True)
    w = p.w
    lam, m_dyn, k, c = p.lam, p.m_dyn, p.k, p.c
    # s = j omega:  m s^2 + (lam + 1)(c s + k) -> ((lam+1)k - m w) + j (lam+1) c omega
    shear_num = lam ** 2 * m_dyn ** 2 * w ** 2
    shear_den = ((lam + 1) * k - m_dyn * w) ** 2 + (lam + 1) ** 2 * c ** 2 * w
    ideal_num = k ** 2 + c_ideal ** 2 * w
    ideal_den = (k - p.m_p * w) ** 2 + c_ideal ** 2 * w
    poly = sp.Poly(sp.expand(shear_num * ideal_den - ideal_num * shear_den), w)
    fn = _lambdify((lam, m_dyn, k, c, p.m_p, c_ideal), poly.all_coeffs())
    return SimpleNamespace(poly=poly, c_ideal=c_ideal, coefficients=fn)


def shear_dominance_frequency(values: Mapping, damped_ideal: bool = True):
    """Frequency above which the shear path exceeds the massless roll-off (Hz).

    Definition: the largest real root ``f_x`` of ``|TF_shear(j w)| = |TF_ideal(j w)|``,
    where ``TF_ideal`` is the massless 1-DOF bipod with the same ``k`` and ``c``
    (``damped_ideal=False``: with ``c = 0``, the dotted line of Fig. 3). For every
    ``f > f_x`` the shear reaction alone is larger than the whole force an ideal bipod
    would transmit. Well above both resonances ``|TF_shear| ~ |lambda|`` and
    ``|TF_ideal| ~ sqrt(k^2 + c^2 w^2) / (m_p w^2)``, so for ``c w << k`` the estimate is
    ``sqrt(k / (|lambda| m_p)) / (2 pi)`` (30.5 Hz for Table 2; the exact roots are
    31.12 Hz damped and 30.53 Hz undamped).

    Parameters
    ----------
    values : mapping
        Bipod parameters (see :data:`PARAMETERS`).
    damped_ideal : bool
        Compare with the damped (default) or undamped massless bipod.

    Returns
    -------
    float or None
        ``None`` when ``lambda = 0`` (the shear path never dominates).
    """
    args = parameter_list(values)
    m_dyn, _, lam = (float(x) for x in numeric().coefficients(*args))
    if lam == 0.0:
        return None
    c_ideal = args[PARAMETERS.index("c")] if damped_ideal else 0.0
    k, c, m_p = (args[PARAMETERS.index(name)] for name in ("k", "c", "m_p"))
    coeffs = np.array(_dominance_polynomial().coefficients(lam, m_dyn, k, c, m_p, c_ideal),
                      dtype=float)
    w0 = k / m_p
    degree = len(coeffs) - 1
    scaled = coeffs * w0 ** np.arange(degree, -1, -1)   # polynomial in w / w0
    scaled = np.trim_zeros(scaled / np.abs(scaled).max(), "f")
    roots = np.roots(scaled)
    real = roots[(np.abs(roots.imag) <= 1e-9 * np.maximum(1.0, np.abs(roots.real)))
                 & (roots.real > 0)].real
    if real.size == 0:
        return None
    w_x = float(real.max())
    # polish the root (Newton on the scaled polynomial)
    derivative = np.polyder(scaled)
    for _ in range(3):
        slope = np.polyval(derivative, w_x)
        if slope == 0:
            break
        w_x -= np.polyval(scaled, w_x) / slope
    return math.sqrt(w_x * w0) / (2 * math.pi)


# -------------------------------------------------------------------- lambda = 0 design

@functools.lru_cache(maxsize=None)
def lambda_zero_solutions(parameter: str) -> tuple:
    """Closed-form values of ``parameter`` that make lambda vanish (SymPy).

    lambda = 0 iff ``I_t + I_b = L^2 [m_t eta_t (1 - eta_t) + m_b eta_b (1 - eta_b)]``:
    the struts' inertia about their base joints equals that of their mass lumped at
    the two ends (each piece's centre of percussion about the base lies at the pin).
    ``m_p``, ``k`` and ``c`` do not enter.

    Returns
    -------
    tuple of sympy.Expr
        All roots (possibly unphysical; :func:`solve_lambda_zero` checks them).
    """
    if parameter not in DESIGN_PARAMETERS:
        _no_dependence(_check_name(parameter))
    p, r = symbols(), derive()
    target = getattr(p, parameter)
    x = sp.Symbol(parameter)          # no assumptions: keep every root
    numerator = r.lambda_numerator.subs(target, x)
    return tuple(sp.simplify(root) for root in sp.solve(numerator, x))


@functools.lru_cache(maxsize=None)
def _numerator_coefficients(parameter: str):
    p, r = symbols(), derive()
    target = getattr(p, parameter)
    poly = sp.Poly(r.lambda_numerator, target)
    coeffs = poly.all_coeffs()
    others = [getattr(p, name) for name in PARAMETERS if name != parameter]
    return _lambdify(others, coeffs), poly.degree()


def _no_dependence(parameter: str):
    raise ModelError(
        f"{parameter}: lambda does not depend on {parameter} (lambda = 0 iff I_t + I_b = "
        "L^2 [m_t eta_t (1 - eta_t) + m_b eta_b (1 - eta_b)]); solve for one of "
        + ", ".join(DESIGN_PARAMETERS))


@dataclass(frozen=True)
class LambdaZeroDesign:
    """A bipod designed for lambda = 0 (no shear plateau in the plane).

    Attributes
    ----------
    parameter : str
        The parameter solved for.
    value : float
        The chosen physical solution (the one closest to the original value).
    solutions : tuple of float
        All physical solutions, sorted.
    parameters : dict
        The full parameter set with ``value`` substituted.
    lam : float
        lambda of ``parameters`` (round-off level).
    """

    parameter: str
    value: float
    solutions: tuple
    parameters: dict
    lam: float


def solve_lambda_zero(parameter: str, values: Mapping) -> LambdaZeroDesign:
    """Solve for one parameter so that lambda = 0, the others given.

    Parameters
    ----------
    parameter : str
        One of :data:`DESIGN_PARAMETERS`.
    values : mapping
        The other :data:`PARAMETERS` (the current value of ``parameter``, if present,
        only selects among several roots).

    Returns
    -------
    LambdaZeroDesign

    Raises
    ------
    ModelError
        If the parameter name is unknown, lambda does not depend on it, or no
        physical value exists (negative mass or inertia, eta outside [0, 1], L <= 0);
        the message names the parameter and the value the condition would need.

    Examples
    --------
    >>> from hexlin.description.geometry import TABLE2_STRUT
    >>> d = solve_lambda_zero("I_t", parameters_from_strut(TABLE2_STRUT, 25.0))
    >>> round(d.value, 6)
    0.0152
    """
    parameter = _check_name(parameter)
    if parameter not in DESIGN_PARAMETERS:
        _no_dependence(parameter)
    given = check_parameters(values, required=[n for n in PARAMETERS if n != parameter])
    current = given.pop(parameter, None)
    fn, _ = _numerator_coefficients(parameter)
    others = [given[name] for name in PARAMETERS if name != parameter]
    coeffs = [float(a) for a in fn(*others)]
    scale = max(abs(a) for a in coeffs) or 1.0
    lead = [a if abs(a) > 1e-14 * scale else 0.0 for a in coeffs]
    roots = _real_roots(lead)
    condition = ("I_t + I_b = L^2 [m_t eta_t (1 - eta_t) + m_b eta_b (1 - eta_b)]")
    if roots is None:   # identically satisfied: any value works
        if current is None:
            raise ModelError(f"{parameter}: lambda is 0 for any value of {parameter} with "
                             "these parameters; give its value")
        roots = [current]
    physical = sorted({float(x) for x in roots if _in_range(parameter, float(x))})
    if not physical:
        if roots:
            shown = ", ".join(f"{x:.6g}" for x in sorted(roots))
            reason = f"lambda = 0 needs {parameter} = {shown}, but {parameter} must be " \
                     f"{_range_text(parameter)}"
        else:
            reason = f"no real {parameter} satisfies {condition}"
        raise ModelError(f"{parameter}: no physical lambda = 0 design with the other "
                         f"parameters given: {reason}")
    value = (min(physical, key=lambda x: abs(x - current)) if current is not None
             else physical[0])
    design = {**given, parameter: value}
    design = {name: design[name] for name in PARAMETERS}
    lam = coefficients(design)["lambda"]
    return LambdaZeroDesign(parameter=parameter, value=value, solutions=tuple(physical),
                            parameters=design, lam=lam)


def _real_roots(coeffs):
    """Real roots of a polynomial of degree <= 2 (highest first); None if identically 0."""
    while coeffs and coeffs[0] == 0.0:
        coeffs = coeffs[1:]
    if not coeffs:
        return None
    if len(coeffs) == 1:
        return []
    if len(coeffs) == 2:
        return [-coeffs[1] / coeffs[0]]
    a, b, c = coeffs
    disc = b * b - 4 * a * c
    if disc < -1e-14 * max(b * b, abs(4 * a * c)):
        return []
    root = math.sqrt(max(disc, 0.0))
    q = -(b + math.copysign(root, b)) / 2   # stable quadratic formula
    if q == 0.0:
        return [0.0]
    return [q / a, c / q]
