"""Closed forms of the planar pin-pin bipod (Sec. 2.2 and 2.3 of the paper).

Two perpendicular struts of the Table 2 kind (two rigid pieces joined by ``k`` and
``c``, see :mod:`hexlin.symbolic.links`) share one pin at a point-mass payload ``m_p``
and turn about fixed pin joints ``B_1``, ``B_2`` in the base. For a force along strut 1
the momentum balances of Sec. 2.3 give the axial reaction ``F_1`` at ``B_1`` and the
shear reaction ``F_2 = lambda (F_1 + F_in)`` at ``B_2``, with

``m_dyn = m_p + m_t + eta_t m_t + eta_b m_b``
    the coefficient of the bipod's linear momentum, ``p = m_dyn x_1'``;
``I_s = I_t + I_b + (m_t eta_t^2 + m_b eta_b^2) L^2``
    the inertia of one strut about its base joint;
``lambda = m_dyn L^2 / (I_s + (m_p + m_t) L^2) - 1``
    the shear ratio; ``|TF_shear| -> |lambda|`` at high frequency (the plateau).

The effective mass of the payload along either strut is
``M_eff = m_p + m_t + I_s / L^2 = m_dyn / (lambda + 1)``.

Conventions
-----------
Derived, and checked against :func:`hexlin.engines.linearize` of the ``bipod`` preset
in ``tests/test_bipod.py``:

* The paper's axes ``x_1``, ``x_2`` are the strut axes, pointing from the base joint
  towards the shared pin. The preset (:func:`hexlin.description.geometry.bipod_links`) has strut
  directions ``n_i`` from the pin towards the base, so in the engine's space frame
  ``e_1 = -n_1 = (sin(beta/2), 0, cos(beta/2))`` and
  ``e_2 = -n_2 = (-sin(beta/2), 0, cos(beta/2))`` with ``beta = pi/2``: ``x_1`` points
  up and to the right (strut 1 has its base joint on the left, at ``x < 0``), ``x_2``
  up and to the left. The triad ``(e_1, e_2, -e_y)`` is right-handed.
* ``alpha`` is the angle of ``F_in`` from ``e_1`` towards ``e_2``:
  ``F_in = cos(alpha) e_1 + sin(alpha) e_2``, i.e. in space-frame (x, z) components
  ``(sin(beta/2 - alpha), cos(beta/2 - alpha))``. The same holds for any strut angle
  ``beta`` (then ``e_2`` is at ``beta`` from ``e_1`` and the basis is oblique).
* ``F_1``, ``F_2`` (and every ``TF`` here) are forces of the BASE ON THE BIPOD, as in
  the paper's momentum balance ``F_1 + F_2 + F_in = m_dyn x_1''``: ``TF_axial -> -1``
  at low frequency. The engine reports forces ON THE BASE, so
  ``TF = -e . (per-link force of the engine)`` and the total is ``-H``.
  The signs of the axes do not matter for the TFs: flipping an axis flips both the
  input component and the reaction component.

All parameters are SI: ``L`` (m), ``k`` (N/m), ``c`` (N s/m), ``eta_t``, ``eta_b``
(fractions of ``L`` from the base joint), ``m_t``, ``m_b``, ``m_p`` (kg), ``I_t``,
``I_b`` (kg m^2, transverse, about each piece's CM). ``s`` is the Laplace variable in
rad/s; the numeric helpers take frequencies in Hz.

Nothing here accepts strings as expressions: parameter names are checked against
:data:`PARAMETERS` and values must be numbers.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import sympy as sp

from ..errors import ModelError, shown
from .bipod_names import DESIGN_PARAMETERS, PARAMETERS  # noqa: F401 (re-exported)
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


# ----------------------------------------------------------------------------- symbols

@functools.lru_cache(maxsize=None)
def symbols() -> SimpleNamespace:
    """The SymPy symbols (with their physical assumptions).

    Returns
    -------
    types.SimpleNamespace
        One symbol per :data:`PARAMETERS` entry, ``s`` (Laplace, complex), ``omega``,
        ``alpha`` (input angle), ``beta`` (angle between the struts), abstract
        ``m_dyn``, ``I_s``, ``lam`` (lambda) used in the compact forms, and ``w``
        (omega squared).
    """
    positive = {"L", "k", "m_p"}
    p = SimpleNamespace(**{
        name: sp.Symbol(name, positive=True) if name in positive
        else sp.Symbol(name, nonnegative=True) for name in PARAMETERS})
    p.s = sp.Symbol("s")
    p.omega = sp.Symbol("omega", positive=True)
    p.w = sp.Symbol("w", positive=True)
    p.alpha = sp.Symbol("alpha", real=True)
    p.beta = sp.Symbol("beta", positive=True)
    p.m_dyn = sp.Symbol("m_dyn", positive=True)
    p.I_s = sp.Symbol("I_s", nonnegative=True)
    p.lam = sp.Symbol("lambda", real=True)
    p.all = tuple(getattr(p, name) for name in PARAMETERS)
    return p


# ------------------------------------------------------------------------ derivation

def _rot(angle):
    return sp.Matrix([sp.cos(angle), sp.sin(angle)])


@functools.lru_cache(maxsize=None)
def derive() -> SimpleNamespace:
    """All closed forms of Sec. 2.2-2.3 as SymPy expressions (derived once).

    The compact forms use the abstract symbols ``m_dyn`` and ``lambda`` as the paper
    prints them; ``expand`` maps these to the raw parameters (see :func:`full`). The
    same TFs solved directly from the Laplace-transformed momentum balances, in the
    raw parameters, are ``tf_axial_balance`` and ``tf_shear_balance`` (the tests check
    that both agree).

    Returns
    -------
    types.SimpleNamespace
        ``m_dyn``, ``I_s``, ``lam`` (in the raw parameters), ``M_eff``;
        ``tf_axial``, ``tf_shear``, ``tf_total`` (``= tf_axial + tf_shear``, the force
        of the base on the bipod along the input) in ``s``, ``m_dyn``, ``lambda``,
        ``k``, ``c``; ``tf_b1``, ``tf_b2`` (2x1, [x_1, x_2] components, input angle
        ``alpha``); ``limit_axial`` (0) and ``limit_shear`` (lambda), the limits for
        ``omega -> oo`` of ``s = j omega``; ``natural_frequency`` (rad/s);
        ``lambda_numerator`` (lambda = 0 iff it is 0); the massless idealisation
        ``k_bar``, ``c_bar``, ``tf_ideal`` (1-DOF, ``m_p``), ``tf_ideal_aligned`` (the
        exact aligned-output TF of the massless 2-DOF bipod for any ``beta``,
        ``alpha``) and ``tf_ideal_vector`` (its full 2x1 base force on the bipod in
        Cartesian components: along ``x_1`` and normal to it, towards ``x_2``);
        ``expand`` (dict).
    """
    p = symbols()
    s, k, c, L = p.s, p.k, p.c, p.L
    m_dyn = p.m_p + p.m_t + p.eta_t * p.m_t + p.eta_b * p.m_b
    I_s = p.I_t + p.I_b + (p.m_t * p.eta_t ** 2 + p.m_b * p.eta_b ** 2) * L ** 2
    lam = m_dyn * L ** 2 / (I_s + (p.m_p + p.m_t) * L ** 2) - 1
    M_eff = p.m_p + p.m_t + I_s / L ** 2
    # lambda = (m_dyn L^2 - I_s - (m_p + m_t) L^2) / (I_s + (m_p + m_t) L^2); m_p cancels
    lambda_numerator = sp.expand(m_dyn * L ** 2 - I_s - (p.m_p + p.m_t) * L ** 2)

    # Sec. 2.3, Laplace transforms of the momentum balances (alpha = 0, x_1 = L theta_2):
    # F_1 + F_2 + F_in = m_dyn s^2 X_1;  L (F_1 + F_in) = (I_s / L + L (m_p + m_t)) s^2 X_1;
    # F_1 = -(c s + k) X_1
    X1, F1, F2, F_in = sp.symbols("X_1 F_1 F_2 F_in")
    balance = sp.solve([F1 + F2 + F_in - m_dyn * s ** 2 * X1,
                        L * (F1 + F_in) - (I_s / L + L * (p.m_p + p.m_t)) * s ** 2 * X1,
                        F1 + (c * s + k) * X1], [X1, F1, F2], dict=True)[0]
    tf_axial_balance = sp.cancel(balance[F1] / F_in)
    tf_shear_balance = sp.cancel(balance[F2] / F_in)
    # the paper's compact forms
    impedance = c * s + k
    den = p.m_dyn * s ** 2 + (p.lam + 1) * impedance
    tf_axial = -(p.lam + 1) * impedance / den
    tf_shear = p.lam * p.m_dyn * s ** 2 / den
    # for orthogonal struts TF_B1 + TF_B2 = tf_total [cos alpha, sin alpha]: the total is
    # along the input and its Lissajous ellipse is a line of half-length |tf_total|
    tf_total = sp.together(tf_axial + tf_shear)
    tf_b1 = sp.Matrix([tf_axial * sp.cos(p.alpha), tf_shear * sp.sin(p.alpha)])
    tf_b2 = sp.Matrix([tf_shear * sp.cos(p.alpha), tf_axial * sp.sin(p.alpha)])
    jw = sp.I * p.omega
    limit_axial = sp.limit(tf_axial.subs(s, jw), p.omega, sp.oo)
    limit_shear = sp.limit(tf_shear.subs(s, jw), p.omega, sp.oo)
    natural_frequency = sp.sqrt((p.lam + 1) * k / p.m_dyn)

    # Sec. 2.2: massless struts, unit strut vectors e_1, e_2 (beta apart), input d
    e1, e2, d = _rot(0), _rot(p.beta), _rot(p.alpha)
    geometric = e1 * e1.T + e2 * e2.T            # K = k * geometric, C = c * geometric
    # d^T G d = (d . e_1)^2 + (d . e_2)^2, and d . e_i is the cosine of the angle between
    alignment = sp.cos(p.alpha) ** 2 + sp.cos(p.beta - p.alpha) ** 2
    k_bar, c_bar = k * alignment, c * alignment
    tf_ideal = -(c_bar * s + k_bar) / (p.m_p * s ** 2 + c_bar * s + k_bar)
    # exact massless 2-DOF: m_p x'' + (c s + k) G x = d F_in; base on bipod: -(c s + k) G x
    dyn = p.m_p * s ** 2 * sp.eye(2) + impedance * geometric
    tf_ideal_vector = -impedance * geometric * dyn.adjugate() * d / sp.expand(dyn.det())
    tf_ideal_aligned = (d.T * tf_ideal_vector)[0]

    expand = {p.m_dyn: m_dyn, p.lam: lam, p.I_s: I_s}
    return SimpleNamespace(
        m_dyn=m_dyn, I_s=I_s, lam=lam, M_eff=M_eff, lambda_numerator=lambda_numerator,
        tf_axial=tf_axial, tf_shear=tf_shear, tf_total=tf_total, tf_b1=tf_b1, tf_b2=tf_b2,
        tf_axial_balance=tf_axial_balance, tf_shear_balance=tf_shear_balance,
        limit_axial=limit_axial, limit_shear=limit_shear,
        natural_frequency=natural_frequency, k_bar=k_bar, c_bar=c_bar, tf_ideal=tf_ideal,
        tf_ideal_vector=tf_ideal_vector, tf_ideal_aligned=tf_ideal_aligned, expand=expand)


def full(expr):
    """An expression of :func:`derive` with ``m_dyn``, ``lambda``, ``I_s`` expanded.

    Parameters
    ----------
    expr : sympy.Expr
        An expression in the symbols of :func:`symbols` and the derived ``m_dyn``,
        ``lam``, ``I_s`` (built by hexlin, never parsed from user text).

    Returns
    -------
    sympy.Expr
        The same in the parameters of :data:`PARAMETERS` only.
    """
    return sp.sympify(expr).subs(derive().expand)


def is_direction_independent(beta) -> bool:
    """Whether the massless bipod's aligned TF is the same for every input angle.

    Parameters
    ----------
    beta : float or sympy expression
        Angle between the struts (rad). ``sympy.pi / 2`` gives an exact answer.

    Returns
    -------
    bool
        True when ``d TF_aligned / d alpha`` vanishes identically (orthogonal struts).
    """
    p, r = symbols(), derive()
    if isinstance(beta, (int, float)) and not isinstance(beta, bool):
        beta = sp.nsimplify(beta, [sp.pi]) if math.isclose(beta, math.pi / 2) else beta
    tf = r.tf_ideal_aligned.subs(p.beta, beta)
    derivative = sp.simplify(sp.diff(tf, p.alpha))
    return derivative == 0


# ------------------------------------------------------------------ Lissajous ellipse

def lissajous_axes(v) -> tuple:
    """Semi-axes of the ellipse traced by ``Re(v e^{j w t})`` for complex 2-vectors.

    ``Re(v e^{j w t}) = [Re v, Im v] [cos w t, -sin w t]^T``, so the semi-axes are the
    singular values of the real 2x2 matrix ``[Re v, Im v]``:
    ``sigma^2 = (|v|^2 +- |v^T v|) / 2`` (``v^T v`` without conjugation).

    Parameters
    ----------
    v : array_like, complex, shape (..., 2)

    Returns
    -------
    (major, minor) : tuple of ndarray, shape (...)
        The major semi-axis is the largest force magnitude over one period: the
        paper's total force magnitude.
    """
    v = np.asarray(v, dtype=complex)
    if v.shape[-1:] != (2,):
        raise ModelError(f"v: must have a last axis of length 2, got shape {v.shape}")
    scale = np.max(np.abs(v), axis=-1)
    u = v / np.where(scale > 0, scale, 1.0)[..., None]     # no under/overflow in squares
    norm2 = np.sum(np.abs(u) ** 2, axis=-1)
    cross = np.abs(np.sum(u * u, axis=-1))
    major = scale * np.sqrt((norm2 + cross) / 2)
    minor = scale * np.sqrt(np.clip(norm2 - cross, 0.0, None) / 2)
    return major, minor


def lissajous_major_expr(v1, v2):
    """Symbolic major semi-axis of ``Re(v e^{j w t})`` for ``v = (v1, v2)``.

    Parameters
    ----------
    v1, v2 : sympy.Expr
        Complex components of the vector.

    Returns
    -------
    sympy.Expr
        ``sqrt((|v1|^2 + |v2|^2 + |v1^2 + v2^2|) / 2)``.
    """
    norm2 = sp.Abs(v1) ** 2 + sp.Abs(v2) ** 2
    return sp.sqrt((norm2 + sp.Abs(v1 ** 2 + v2 ** 2)) / 2)


# ------------------------------------------------------------------ numeric functions

def _lambdify(args, expr):
    return sp.lambdify(args, expr, modules="numpy", cse=True)


@functools.lru_cache(maxsize=None)
def numeric() -> SimpleNamespace:
    """Fast numeric versions of the closed forms (lambdify with cse, built once).

    Every function takes the :data:`PARAMETERS` positionally (floats or arrays);
    the TFs also take ``s`` (complex, rad/s) and the vectors ``alpha`` (rad).

    Returns
    -------
    types.SimpleNamespace
        ``coefficients(*params) -> (m_dyn, I_s, lambda)``; ``tf_axial``, ``tf_shear``,
        ``tf_total`` ``(*params, s)``; ``tf_b1``, ``tf_b2`` ``(*params, s, alpha)``
        (arrays with the component index first); ``tf_ideal(*params, s, beta, alpha)``
        (1-DOF) and ``tf_ideal_vector(*params, s, beta, alpha)`` (exact 2-DOF).
    """
    p, r = symbols(), derive()
    args = p.all
    return SimpleNamespace(
        coefficients=_lambdify(args, [r.m_dyn, r.I_s, r.lam]),
        tf_axial=_lambdify((*args, p.s), full(r.tf_axial)),
        tf_shear=_lambdify((*args, p.s), full(r.tf_shear)),
        tf_total=_lambdify((*args, p.s), full(r.tf_total)),
        tf_b1=_lambdify((*args, p.s, p.alpha), list(full(r.tf_b1))),
        tf_b2=_lambdify((*args, p.s, p.alpha), list(full(r.tf_b2))),
        tf_ideal=_lambdify((*args, p.s, p.beta, p.alpha), r.tf_ideal),
        tf_ideal_vector=_lambdify((*args, p.s, p.beta, p.alpha), list(r.tf_ideal_vector)),
        k_bar=_lambdify((*args, p.beta, p.alpha), r.k_bar),
        c_bar=_lambdify((*args, p.beta, p.alpha), r.c_bar),
    )


def _args(values: Mapping) -> list:
    values = check_parameters(values)
    return [values[name] for name in PARAMETERS]


def coefficients(values: Mapping) -> dict:
    """``m_dyn``, ``I_s`` and ``lambda`` of a bipod.

    Parameters
    ----------
    values : mapping
        All :data:`PARAMETERS` (SI units).

    Returns
    -------
    dict
        ``{"m_dyn": kg, "I_s": kg m^2, "lambda": -}``.

    Examples
    --------
    >>> from hexlin.description.geometry import TABLE2_STRUT
    >>> c = coefficients(parameters_from_strut(TABLE2_STRUT, 25.0))
    >>> round(c["lambda"], 6)
    0.005436
    """
    m_dyn, I_s, lam = numeric().coefficients(*_args(values))
    return {"m_dyn": float(m_dyn), "I_s": float(I_s), "lambda": float(lam)}


def _s(frequency_hz):
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or not np.all(f > 0):
        raise ModelError("frequency_hz: must be finite frequencies > 0 Hz")
    return f, 2j * np.pi * f


def _angle(value, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer,
                                                          np.floating)):
        raise ModelError(f"{name}: must be a number (rad), got {shown(value)}")
    x = float(value)
    if not math.isfinite(x):
        raise ModelError(f"{name}: must be a finite angle (rad), got {shown(x)}")
    return x


def _broadcast(value, shape):
    return np.broadcast_to(np.asarray(value, dtype=complex), shape)


def transfer_functions(values: Mapping, frequency_hz, alpha: float = 0.0) -> dict:
    """The Sec. 2.3 transfer functions of the orthogonal pin-pin bipod on a grid.

    Parameters
    ----------
    values : mapping
        All :data:`PARAMETERS`.
    frequency_hz : array_like
        Frequencies (Hz), > 0.
    alpha : float
        Input angle from ``x_1`` towards ``x_2`` (rad).

    Returns
    -------
    dict of ndarray
        ``frequency_hz``; complex ``axial``, ``shear``, ``total`` (alpha-independent
        scalars, force of the base on the bipod along the input per unit input);
        ``b1``, ``b2`` (shape (n_f, 2), [x_1, x_2] components for ``alpha``);
        ``total_magnitude`` (major semi-axis of the Lissajous ellipse of
        ``b1 + b2``); ``ideal`` (massless 1-DOF with the same ``k``, ``c``) and
        ``ideal_undamped`` (the same with ``c = 0``, Fig. 3's dotted line).
    """
    args = _args(values)
    alpha = _angle(alpha, "alpha")
    f, s = _s(frequency_hz)
    fn = numeric()
    shape = s.shape
    b1 = np.stack([_broadcast(x, shape) for x in fn.tf_b1(*args, s, alpha)], axis=-1)
    b2 = np.stack([_broadcast(x, shape) for x in fn.tf_b2(*args, s, alpha)], axis=-1)
    undamped = list(args)
    undamped[PARAMETERS.index("c")] = 0.0
    right = math.pi / 2
    return {
        "frequency_hz": f,
        "axial": _broadcast(fn.tf_axial(*args, s), shape),
        "shear": _broadcast(fn.tf_shear(*args, s), shape),
        "total": _broadcast(fn.tf_total(*args, s), shape),
        "b1": b1, "b2": b2,
        "total_magnitude": lissajous_axes(b1 + b2)[0],
        "ideal": _broadcast(fn.tf_ideal(*args, s, right, alpha), shape),
        "ideal_undamped": _broadcast(fn.tf_ideal(*undamped, s, right, alpha), shape),
    }


def idealised(values: Mapping, beta: float = math.pi / 2, alpha: float = 0.0) -> dict:
    """The massless 1-DOF equivalent of Sec. 2.2 for any strut angle and input angle.

    With massless struts, ``K = k (e_1 e_1^T + e_2 e_2^T)`` and ``C = c/k K``.
    ``k_bar = d^T K d = k (cos^2 alpha + cos^2 (beta - alpha))`` (and ``c_bar`` alike)
    is the stiffness along the input ``d``. The 1-DOF model is exact when ``d`` is a
    principal direction of ``K`` (on the struts' bisector or normal to it) or when the
    struts are orthogonal (``K = k E``: ``k_bar = k``, ``c_bar = c`` for every
    ``alpha``); otherwise the payload also moves across ``d``.

    Parameters
    ----------
    values : mapping
        The :data:`PARAMETERS` (only ``k``, ``c``, ``m_p`` matter; struts massless).
    beta : float
        Angle between the struts (rad), in (0, pi).
    alpha : float
        Input angle from strut 1's axis towards strut 2's (rad).

    Returns
    -------
    dict
        ``k_bar`` (N/m), ``c_bar`` (N s/m), ``natural_frequency_hz``.
    """
    args = _args(values)
    beta = _angle(beta, "beta")
    if not 0 < beta < math.pi:
        raise ModelError(f"beta: must be an angle between 0 and pi (rad), got {shown(beta)}")
    alpha = _angle(alpha, "alpha")
    fn = numeric()
    k_bar = float(fn.k_bar(*args, beta, alpha))
    c_bar = float(fn.c_bar(*args, beta, alpha))
    m_p = args[PARAMETERS.index("m_p")]
    return {"k_bar": k_bar, "c_bar": c_bar,
            "natural_frequency_hz": math.sqrt(k_bar / m_p) / (2 * math.pi)}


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
    args = _args(values)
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


__all__ = [
    "DESIGN_PARAMETERS",
    "LambdaZeroDesign",
    "PARAMETERS",
    "check_parameters",
    "check_value",
    "coefficients",
    "derive",
    "full",
    "idealised",
    "is_direction_independent",
    "lambda_zero_solutions",
    "lissajous_axes",
    "lissajous_major_expr",
    "numeric",
    "parameters_from_strut",
    "shear_dominance_frequency",
    "solve_lambda_zero",
    "symbols",
    "transfer_functions",
    "unit",
]
