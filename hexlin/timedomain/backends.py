"""The two back ends of the time-domain right-hand sides.

``"compiled"``: loop kernels compiled by numba with the scalar strut functions generated
from the SymPy link equations (:func:`hexlin.symbolic.codegen.compiled`), one state at a
time; ``"numpy"``: the lambdified strut functions (:class:`LinkGroup`) and a numpy
assembly. :func:`choose_backend` picks one; :func:`ideal_kernel` packs an ideal-joint
model for its compiled kernels (:class:`~hexlin.timedomain.NonlinearModel`).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..engines.ideal import link_parameters
from ..errors import ModelError
from ..symbolic import codegen

#: The back ends a time-domain model takes (``auto``: compiled when numba is usable).
BACKENDS = ("auto", "compiled", "numpy")


def choose_backend(backend: str) -> str:
    """The back end to use: ``compiled`` or ``numpy``.

    Parameters
    ----------
    backend : str
        One of :data:`BACKENDS`; ``"auto"`` is ``compiled`` when numba is usable
        (:func:`hexlin.symbolic.codegen.numba_available`).

    Returns
    -------
    str
    """
    if backend not in BACKENDS:
        raise ModelError(f"backend: must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "auto":
        return "compiled" if codegen.numba_available() else "numpy"
    if backend == "compiled" and not codegen.numba_available():
        raise ModelError("backend: 'compiled' needs numba (pip install \"hexlin[fast]\") "
                         "and HEXLIN_NUMBA unset or 1; use backend='numpy'")
    return backend


def ideal_kernel(model, jit: bool = True) -> SimpleNamespace:
    """The compiled right-hand sides of an ideal-joint model and the arrays they take.

    Parameters
    ----------
    model : hexlin.timedomain.NonlinearModel
        The model (its links, payload, locks, rigid rotors' momentum and rotors on their
        bearings).
    jit : bool
        Compile with numba (``False``: the same kernels as plain Python).

    Returns
    -------
    types.SimpleNamespace
        ``rhs``: ``rhs(y, wrench, out, *data)`` (``ideal_rhs``, False if the mass matrix is
        not positive definite) with ``data``; ``ramped``: ``ramped(t, y, packed)``
        (``ideal_rhs_ramped``) with ``packed``, the model in one array.
    """
    module = codegen.compiled(jit).module
    n = model.n_links
    params = np.empty((n, module.N_PARAMETERS))
    kinds = np.empty(n, dtype=np.int64)
    for bc, (idx, values) in link_parameters(model.manipulator).items():
        params[idx] = np.array(values).T
        kinds[idx] = 0 if bc == "pin-slider" else 1
    n_pre = max(module.N_PRE_PIN_SLIDER, module.N_PRE_PIN_PIN)
    pre = np.zeros((n, max(n_pre, 1)))
    for i in range(n):
        fill = module.strut_pre_pin_slider if kinds[i] == 0 else module.strut_pre_pin_pin
        fill(params[i], pre[i])
    free = np.array([1.0 if i in model.free_translations else 0.0 for i in range(3)]
                    + [1.0 if j in model.free_rotations else 0.0 for j in range(3)])
    rotated = not bool(np.array_equal(model.R0, np.eye(3)))
    rotors = np.array([bearing_rotor_row(rotor) for rotor in model.bearing_rotors],
                      dtype=float).reshape(-1, module.ROTOR_ENTRIES)
    data = (np.ascontiguousarray(model.pins), np.ascontiguousarray(model.u_body),
            np.ascontiguousarray(model.R0, dtype=float), rotated, float(model.mass),
            np.ascontiguousarray(model.inertia), kinds, params, pre, free,
            np.array(model.rotor_momentum, dtype=float), rotors)
    packed = np.concatenate([
        [n, pre.shape[1]], kinds, data[2].ravel(), [data[4]], data[5].ravel(), free,
        [float(data[3])], data[0].ravel(), data[1].ravel(), params.ravel(),
        pre.ravel(), data[10], [len(rotors)], rotors.ravel()]).astype(float)
    return SimpleNamespace(rhs=module.ideal_rhs, data=data, ramped=module.ideal_rhs_ramped,
                           packed=packed)


def bearing_rotor_row(rotor) -> np.ndarray:
    """A rotor on its bearings as the compiled kernels' row (``bearing_rotor``).

    Parameters
    ----------
    rotor : hexlin.timedomain.rotor_bodies.BearingRotor

    Returns
    -------
    ndarray, shape (37,)
        ``[m, I_t, J_p, Omega, free_spin, p, axis, rest CM, a0, K, C, k_rocking,
        c_rocking]``.
    """
    return np.concatenate([
        [rotor.mass, rotor.transverse, rotor.polar, rotor.speed, float(rotor.free_spin)],
        rotor.p, rotor.axis, rotor.rest_cm, rotor.a0, rotor.K.ravel(), rotor.C.ravel(),
        [rotor.kt, rotor.ct]])


class LinkGroup:
    """The links of one boundary condition: parameters and their numpy strut functions.

    Parameters
    ----------
    bc : str
        The boundary condition (``pin-slider`` or ``pin-pin``).
    idx : ndarray of int
        The links' positions in the manipulator.
    params : list of ndarray
        Their :data:`hexlin.symbolic.links.PARAMETERS` (one array per parameter).
    """

    def __init__(self, bc: str, idx: np.ndarray, params: list):
        self.bc, self.idx = bc, idx
        self.params = [np.asarray(x, dtype=float) for x in params]
        self.params_column = [x[:, None] for x in self.params]
        self.numeric = codegen.numeric_nonlinear(bc)
        pre, self._main, constant, self._varying = codegen.pin_dynamics_code(bc)
        n = len(idx)
        self._pre = [np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy()
                     for x in pre(*self.params)]
        self._template = np.repeat(constant[:, None], n, axis=1)

    def pin_dynamics(self, u: np.ndarray, v: np.ndarray):
        """``M_s`` (n, 3, 3) and ``h`` (n, 3) of the links' pins.

        Parameters
        ----------
        u, v : ndarray, shape (3, n)
            Pin displacements and velocities.

        Returns
        -------
        tuple of ndarray
        """
        out = self._template.copy()
        values = self._main(*self.params, *self._pre, u[0], u[1], u[2], v[0], v[1], v[2])
        for k, value in zip(self._varying, values):
            out[k] = value
        return out[:9].T.reshape(-1, 3, 3), out[9:].T
