"""The model's side of an update: FRFs and poles of a batch of designs near a model.

:func:`predict` evaluates the designs' FRFs at the measured sets' frequencies and entries,
:func:`model_poles` their poles: by the batched engine (:func:`hexlin.design.batch.assemble`)
when every measured input is a payload force or torque and every output a base force or
moment or a payload motion (and the joints are ideal), otherwise one exact model per design.
:func:`hexlin.correlate.updating.update` differentiates them over one batch of perturbed
designs.
"""

from __future__ import annotations

import numpy as np

from ..conventions import group_signals
from ..design.batch import (DesignBase, assemble_valid, batch_first_order, batch_response,
                            batchable, build, check_parameter_names, design_base,
                            link_parameter)
from ..engines import linearize
from ..engines.linalg import first_order
from ..engines.model import LinearModel
from ..errors import ModelError

_PAYLOAD_INPUTS = group_signals("payload_wrench", 0, "input")
_BASE_OUTPUTS = group_signals("base_wrench", 0)
_MOTION_OUTPUTS = group_signals("payload_motion", 0)


def as_base(model) -> DesignBase:
    """The :class:`~hexlin.design.batch.DesignBase` of a preset, file, Manipulator or model.

    Parameters
    ----------
    model : str, path-like, Manipulator, LinearModel or DesignBase

    Returns
    -------
    DesignBase
    """
    if isinstance(model, LinearModel):
        model = model.manipulator
    return design_base(model)


def parameter_value(base: DesignBase, name: str) -> float:
    """The starting model's value of a design parameter (``strut.k``, ``link3.c``, ...).

    Parameters
    ----------
    base : DesignBase
    name : str

    Returns
    -------
    float
    """
    m = base.manipulator
    check_parameter_names(base, [name])
    link = link_parameter(name)
    if link is not None:
        return float(getattr(m.links[link[0]].strut, link[1]))
    group, _, key = name.partition(".")
    if group == "strut":
        values = [getattr(link.strut, key) for link in m.links]
        if max(values) != min(values):
            raise ModelError(f"parameters.{name}: the links' values differ "
                             f"({min(values):g}-{max(values):g}); name them per link "
                             f"(link1.{key}, ...)")
        return float(values[0])
    if name == "payload.mass":
        return float(m.payload.mass)
    if name in ("payload.Ixx", "payload.Iyy", "payload.Izz"):
        i = ("Ixx", "Iyy", "Izz").index(key)
        return float(m.payload.inertia[i, i])
    if name == "payload.cm_offset":
        return 0.0
    if group == "hexapod" and key in base.hexapod:
        return float(base.hexapod[key])
    if group == "joint" and base.joint and key in base.joint:
        return float(base.joint[key])
    raise ModelError(f"parameters.{name}: not a number the update can vary (give its "
                     "starting value in x0)")


def _fast(base: DesignBase, names, tests) -> bool:
    """Whether the batched engine computes every measured entry."""
    if not batchable(base, names):
        return False
    return all(set(t.inputs) <= set(_PAYLOAD_INPUTS)
               and set(t.outputs) <= set(_BASE_OUTPUTS) | set(_MOTION_OUTPUTS) for t in tests)


def predict(base: DesignBase, names, X, tests) -> list:
    """The model's FRFs of designs ``X`` at the measured sets' frequencies and entries.

    Parameters
    ----------
    base : DesignBase
        The starting model.
    names : sequence of str
        Parameter names (columns of ``X``).
    X : array_like, shape (N, p)
        Parameter values of N designs.
    tests : sequence of FrequencyResponse
        The measured sets (their frequencies, inputs and outputs are used).

    Returns
    -------
    list of ndarray, shape (N, n_f, n_out, n_in), complex
        One per test.
    """
    X = np.atleast_2d(np.asarray(X, float))
    names = list(names)
    if names and _fast(base, names, tests):
        arrays = assemble_valid(base, names, X)
        coords = list(arrays["coordinates"])
        solved = {}  # tests on one grid share the solve and the base wrench
        out = []
        for t in tests:
            key = (np.asarray(t.frequency_hz).tobytes(), t.inputs)
            if key not in solved:
                solved[key] = batch_response(arrays, t.frequency_hz,
                                             [_PAYLOAD_INPUTS.index(i) for i in t.inputs])
            Q, base_wrench = solved[key]
            Y = np.zeros(Q.shape[:2] + (len(t.outputs), len(t.inputs)), complex)
            for r, name in enumerate(t.outputs):
                if name in _BASE_OUTPUTS:
                    Y[:, :, r] = base_wrench[:, :, _BASE_OUTPUTS.index(name)]
                elif name[len("payload_"):] in coords:
                    Y[:, :, r] = Q[:, :, coords.index(name[len("payload_"):])]
            out.append(Y)
        return out
    out = [np.empty((len(X), len(t.frequency_hz), len(t.outputs), len(t.inputs)), complex)
           for t in tests]
    for n, x in enumerate(X):
        model = linearize(build(base, dict(zip(names, x))))
        for Y, t in zip(out, tests):
            Y[n] = model.transfer_matrix(t.frequency_hz, inputs=list(t.inputs),
                                         outputs=list(t.outputs)).H
    return out


def model_poles(base: DesignBase, names, X) -> np.ndarray:
    """``|pole| / 2 pi`` (Hz) of the designs ``X``, upper half plane, sorted.

    Through the batched engine (one :func:`~hexlin.design.batch.assemble`, batched
    eigenvalues of the first-order form) for ideal joints and no ``joint.*``
    parameter, otherwise one exact model per design.

    Parameters
    ----------
    base : DesignBase
    names : sequence of str
    X : array_like, shape (N, p)

    Returns
    -------
    ndarray, shape (N, n_poles)
    """
    X = np.atleast_2d(np.asarray(X, float))
    names = list(names)
    if names and batchable(base, names):
        poles = np.linalg.eigvals(batch_first_order(assemble_valid(base, names, X))[0])
    else:
        poles = np.array([np.linalg.eigvals(first_order(
            m.M, m.C, m.K, m.B, m.Wq, m.Wv, m.Wa)[0]) for m in (
            linearize(build(base, dict(zip(names, x)))) for x in X)])
    hz = np.sort(np.where(poles.imag > 0, np.abs(poles), np.inf), axis=1) / (2 * np.pi)
    return hz[:, :int(np.isfinite(hz[0]).sum())]


__all__ = ["as_base", "model_poles", "parameter_value", "predict"]
