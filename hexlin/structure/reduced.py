"""A matrices structure reduced to its lowest modes or to its Craig-Bampton form.

:func:`reduce` turns a (dense or sparse)
:class:`~hexlin.structure.matrix_structure.MatrixStructure`
into a :class:`~hexlin.structure.modal_structure.ModalStructure` (the lowest modes, optionally
with the truncated modes' residual flexibility) or into a smaller dense matrix structure
(Craig-Bampton); the eigensolvers are :mod:`hexlin.structure.reduction`'s.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError, shown
from .convergence import MODE_MARGIN
from .matrix_structure import MatrixStructure, matrices
from .modal_structure import modal
from .reduction import factor, lowest_modes


def _rows(structure) -> tuple:
    """The DOFs of the coupling rows: the interface (or joints), then the outputs."""
    if structure.joints is not None:
        joints = [list(j) for j in structure.joints]
    else:
        joints = None
    return joints, list(structure.output_dofs.values())


def _damping_ratios(structure, phi, w2, modal_damping):
    """Each kept mode's damping ratio: given, the structure's deferred modal damping, or
    its ``C`` projected on the modes (which must be diagonal there: modal or Rayleigh)."""
    if modal_damping is not None:
        zeta = np.broadcast_to(np.asarray(modal_damping, float), w2.shape)
        if not np.all(np.isfinite(zeta)) or np.any(zeta < 0):
            raise ModelError(f"reduce.modal_damping: must be ratios >= 0, got "
                             f"{shown(modal_damping)}")
        return zeta
    if getattr(structure, "modal_damping", None) is not None:
        zeta = np.asarray(structure.modal_damping, float)
        return np.broadcast_to(zeta, w2.shape) if zeta.ndim == 0 else zeta[:len(w2)]
    Cm = phi.T @ (structure.C @ phi)
    diagonal = np.diag(Cm).copy()
    off = np.abs(Cm - np.diag(diagonal)).max(initial=0.0)
    if off > 1e-8 * max(np.abs(diagonal).max(initial=0.0), 1e-300):
        raise ModelError("structure.C: not diagonal in the kept modes (non-proportional "
                         "damping); give modal_damping or rayleigh, or reduce with "
                         "craig_bampton=True")
    omega = np.sqrt(np.clip(w2, 0, None))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(omega > 0, diagonal / (2 * omega), 0.0)


def reduce(structure, n_modes=None, band_top_hz=None, residual: bool = False,
           craig_bampton: bool = False, modal_damping=None,
           margin: float = MODE_MARGIN) -> MatrixStructure:
    """A ``matrices`` structure reduced to its lowest modes, or to its Craig-Bampton form.

    Modes (default): a ``modal`` structure with the kept modes' mass-normalised shapes at
    the interface (or joints) and the outputs, their damping ratios (``modal_damping``,
    the structure's own modal damping, or its ``C`` projected on them, exact for Rayleigh
    damping) and, with ``residual``, the truncated modes' static flexibility over those
    rows, ``R = S K^-1 S^T - Phi Lambda^-1 Phi^T`` (K regular: no rigid-body modes).

    Craig-Bampton: the interface (or joint) and output DOFs kept as physical DOFs, the
    others as static constraint modes ``-K_ii^-1 K_ib`` plus the lowest fixed-interface
    modes; a dense ``matrices`` structure of (kept DOFs + modes), damping projected
    (``C`` or Rayleigh) or modal on the reduced model.

    Parameters
    ----------
    structure : Structure
        A ``matrices`` structure, dense or sparse
        (:func:`hexlin.structure.matrix_structure.matrices`).
    n_modes : int, optional
        Modes kept (fixed-interface modes for Craig-Bampton).
    band_top_hz : float, optional
        Instead of ``n_modes``: the modes a band up to this frequency needs (Hz), the
        lowest up to the first at or above ``margin`` times it.
    residual : bool
        Add the residual flexibility (modes only).
    craig_bampton : bool
        The Craig-Bampton form instead of modes.
    modal_damping : float or array_like, optional
        Damping ratio of every kept mode (one for all or one a mode).
    margin : float
        See ``band_top_hz``.

    Returns
    -------
    ModalStructure or MatrixStructure
        The modes, or the Craig-Bampton form.

    Examples
    --------
    >>> from hexlin.structure import reduce
    >>> from hexlin.structure.examples import panel
    >>> reduce(panel(), n_modes=20).n
    20
    """
    if not isinstance(structure, MatrixStructure) or structure.kind != "matrices":
        raise ModelError("reduce: needs a matrices structure (M, K), got "
                         f"{getattr(structure, 'kind', type(structure).__name__)}")
    if craig_bampton and residual:
        raise ModelError("reduce.residual: a Craig-Bampton form keeps its interface DOFs "
                         "(nothing truncated at them); give residual only for modes")
    joints, outputs = _rows(structure)
    names = list(structure.output_dofs)
    if craig_bampton:
        return _craig_bampton(structure, joints, outputs, names, n_modes, band_top_hz,
                              modal_damping, margin)
    w2, phi = lowest_modes(structure.M, structure.K, n_modes, band_top_hz, margin)
    zeta = _damping_ratios(structure, phi, w2, modal_damping)
    rows = ([d for j in joints for d in j] if joints is not None
            else list(structure.interface)) + outputs
    R = None
    if residual:
        if np.any(w2 <= 1e-12 * max(w2.max(), 1e-300)):
            raise ModelError("reduce.residual: the structure has rigid-body modes (K "
                             "singular): its static flexibility needs inertia relief, not "
                             "provided")
        lu, _ = factor(structure.K)
        pick = np.zeros((structure.n, len(rows)))
        pick[rows, np.arange(len(rows))] = 1.0
        static = pick.T @ lu.solve(pick)
        R = static - phi[rows] / w2 @ phi[rows].T
        sigma, U = np.linalg.eigh((R + R.T) / 2)
        R = (U * np.clip(sigma, 0, None)) @ U.T
    freq = np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)
    out = phi[outputs]
    if joints is not None:
        shapes = np.zeros((len(joints), 6, len(w2)))
        for i, j in enumerate(joints):
            shapes[i, :len(j)] = phi[j]
        if R is not None and any(len(j) == 3 for j in joints):
            raise ModelError("reduce.residual: three-DOF joints with a residual flexibility "
                             "(its rows are six a joint); give six DOFs a joint")
        return modal(freq, zeta, joints=shapes, outputs=out, output_names=names,
                     name=structure.name, residual=R)
    return modal(freq, zeta, interface=phi[list(structure.interface)], outputs=out,
                 output_names=names, name=structure.name, residual=R)


def _craig_bampton(structure, joints, outputs, names, n_modes, band_top_hz, modal_damping,
                   margin) -> MatrixStructure:
    """The Craig-Bampton form (see :func:`reduce`)."""
    import scipy.sparse

    M, K = scipy.sparse.csc_array(structure.M), scipy.sparse.csc_array(structure.K)
    n = structure.n
    kept = ([d for j in joints for d in j] if joints is not None
            else list(structure.interface)) + outputs
    boundary = list(dict.fromkeys(kept))
    inner = np.setdiff1d(np.arange(n), boundary)
    Kii, Kib = K[inner][:, inner], K[inner][:, boundary]
    Mii = M[inner][:, inner]
    lu, _ = factor(Kii, "structure.K (interior DOFs)")
    psi = -lu.solve(Kib.toarray())
    w2, phi = lowest_modes(Mii, Kii, n_modes, band_top_hz, margin)
    nb = len(boundary)
    T = np.zeros((n, nb + len(w2)))
    T[boundary, np.arange(nb)] = 1.0
    T[np.ix_(inner, np.arange(nb))] = psi
    T[np.ix_(inner, nb + np.arange(len(w2)))] = phi
    Mr, Kr = T.T @ (M @ T), T.T @ (K @ T)
    Mr, Kr = (Mr + Mr.T) / 2, (Kr + Kr.T) / 2
    where = {d: k for k, d in enumerate(boundary)}
    options = {}
    if modal_damping is not None:
        options["modal_damping"] = modal_damping
    elif getattr(structure, "modal_damping", None) is not None:
        options["modal_damping"] = structure.modal_damping
    else:
        C = scipy.sparse.csc_array(structure.C) if not isinstance(structure.C, np.ndarray) \
            else structure.C
        options["C"] = T.T @ (C @ T)
        options["C"] = (options["C"] + options["C"].T) / 2
    common = {"outputs": {k: where[d] for k, d in zip(names, outputs)},
              "name": f"{structure.name} (Craig-Bampton)"}
    if joints is not None:
        common["joints"] = [[where[d] for d in j] for j in joints]
    else:
        common["interface"] = [where[d] for d in structure.interface]
    return matrices(Mr, Kr, **options, **common)


__all__ = ["reduce"]
