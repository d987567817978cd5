"""The bipod's closed forms as SymPy expressions, and their lambdified numeric versions.

Sec. 2.2 and 2.3 of the paper, derived once per process (see :mod:`hexlin.symbolic.bipod`
for the conventions and the evaluation on a frequency grid).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from types import SimpleNamespace

import sympy as sp

from .bipod_names import PARAMETERS
from .bipod_parameters import parameter_list, parameters_from_strut  # noqa: F401 (doctest)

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
    m_dyn, I_s, lam = numeric().coefficients(*parameter_list(values))
    return {"m_dyn": float(m_dyn), "I_s": float(I_s), "lambda": float(lam)}

