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

The closed forms live in three modules beside this one, all re-exported here (one
namespace, ``from hexlin.symbolic import bipod``): :mod:`.bipod_parameters` (names,
units, ranges and validation), :mod:`.bipod_derivation` (the SymPy derivation and its
lambdified numeric versions) and :mod:`.bipod_design` (shear dominance, lambda = 0).
This module evaluates the transfer functions on a frequency grid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..errors import ModelError, shown
# the closed forms' one namespace: their parameters, derivation and design re-exported
from .bipod_derivation import (coefficients, derive, full, is_direction_independent,  # noqa: F401
                               lissajous_major_expr, numeric, symbols)
from .bipod_design import (LambdaZeroDesign, lambda_zero_solutions,  # noqa: F401
                           shear_dominance_frequency, solve_lambda_zero)
from .bipod_names import DESIGN_PARAMETERS, PARAMETERS  # noqa: F401 (re-exported)
from .bipod_parameters import (check_parameters, check_value, parameter_list,  # noqa: F401
                               parameters_from_strut, unit)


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
    args = parameter_list(values)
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
    args = parameter_list(values)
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



__all__ = [
    "idealised",
    "lissajous_axes",
    "transfer_functions",
]
