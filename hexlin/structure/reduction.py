"""A finite-element structure reduced to what the coupling needs: its lowest modes
(shift-invert Lanczos, ``scipy.sparse.linalg.eigsh``) or its Craig-Bampton form.

The structure's ``M``, ``K`` (dense or ``scipy.sparse``, tens of thousands of DOFs) are
factorised once, ``K - sigma M = L D L^T`` (SuperLU in symmetric mode, diagonal pivots):
by Sylvester's law of inertia the negative pivots count the modes below ``sigma``, so a
band's modes are counted before they are computed (and a negative pivot at a negative
shift proves ``K`` indefinite), and the same factorisation is the shift-invert operator
of the Lanczos iteration, which gives the lowest modes mass-normalised.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError, shown
from .convergence import MODE_MARGIN
from .description import Structure, matrices, modal

#: Modes a Lanczos run computes at most: more are found in slices about higher shifts
#: (each run's cost grows with the square of its basis).
SLICE_MODES = 200
#: Shift of the lowest-mode iteration, as a fraction of the mean ``K_ii / M_ii`` below
#: zero: a free structure's singular K needs a shift, and a negative one keeps every
#: mode above it (the lowest come first).
SHIFT_FRACTION = 1e-6


def _sparse(a):
    import scipy.sparse

    return scipy.sparse.csc_array(a)


def factor(A, field: str = "structure.K"):
    """``A = P^T L D L^T P`` of a sparse symmetric matrix with its inertia.

    Parameters
    ----------
    A : sparse or ndarray, shape (n, n)
        Symmetric.
    field : str
        Named in the message of a singular matrix.

    Returns
    -------
    tuple
        ``(lu, negative)``: the ``scipy.sparse.linalg.SuperLU`` factorisation and the
        number of negative eigenvalues of ``A`` (its negative pivots; None where SuperLU
        left the diagonal to pivot, so that the pivots are not ``D``).
    """
    import scipy.sparse.linalg

    try:
        lu = scipy.sparse.linalg.splu(_sparse(A), permc_spec="MMD_AT_PLUS_A",
                                      diag_pivot_thresh=0.0,
                                      options={"SymmetricMode": True})
    except RuntimeError:
        raise ModelError(f"{field}: the shifted matrix is singular (a factorisation met a zero "
                         "pivot)") from None
    symmetric = bool(np.all(lu.perm_r == lu.perm_c))
    return lu, int(np.sum(lu.U.diagonal() < 0)) if symmetric else None


def _rows(structure) -> tuple:
    """The DOFs of the coupling rows: the interface (or joints), then the outputs."""
    if structure.joints is not None:
        joints = [list(j) for j in structure.joints]
    else:
        joints = None
    return joints, list(structure.output_dofs.values())


def lowest_modes(M, K, n_modes=None, band_top_hz=None, margin: float = MODE_MARGIN):
    """The lowest modes of ``K phi = omega^2 M phi``, mass-normalised, by shift-invert
    Lanczos.

    Parameters
    ----------
    M, K : sparse or ndarray, shape (n, n)
        Mass (positive definite) and stiffness (positive semi-definite), symmetric.
    n_modes : int, optional
        How many.
    band_top_hz : float, optional
        Instead: the modes a band needs, the lowest up to the first at or above
        ``margin`` times its top (as :func:`hexlin.structure.convergence.modes_for_band`),
        counted by the inertia of ``K - (2 pi margin f)^2 M``.
    margin : float
        See ``band_top_hz``.

    Returns
    -------
    tuple
        ``(omega2, phi)``: eigenvalues (rad^2/s^2, ascending) and mass-normalised shapes
        (n x n_modes).
    """
    import scipy.sparse.linalg

    M, K = _sparse(M), _sparse(K)
    n = M.shape[0]
    if (n_modes is None) == (band_top_hz is None):
        raise ModelError("reduce: give n_modes or band_top_hz (one of them)")
    if band_top_hz is not None:
        top = _positive(band_top_hz, "reduce.band_top_hz") * margin
        _, below = factor(K - (2 * np.pi * top) ** 2 * M)
        if below is None:
            raise ModelError("reduce.band_top_hz: the modes below the band's top could not "
                             "be counted (the factorisation pivoted off the diagonal); give "
                             "n_modes")
        n_modes = below + 1
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or n_modes < 1:
        raise ModelError(f"reduce.n_modes: must be a whole number >= 1, got {shown(n_modes)}")
    n_modes = int(min(n_modes, n))
    if n_modes >= n - 1 or n <= 200:  # small: every mode, dense
        import scipy.linalg

        w2, phi = scipy.linalg.eigh(K.toarray(), M.toarray(), subset_by_index=[0, n_modes - 1])
        return w2, phi
    d = K.diagonal() / M.diagonal()
    sigma = -SHIFT_FRACTION * max(float(np.mean(np.abs(d))), 1e-300)
    lu, negative = factor(K - sigma * M)
    if negative:
        raise ModelError(f"structure.K: must be positive semi-definite; {negative} "
                         f"eigenvalue(s) of (K, M) below {sigma:.3g} (rad/s)^2")
    values, vectors = _nearest(K, M, sigma, lu, min(n_modes, SLICE_MODES))
    while len(values) < n_modes:  # spectrum slicing: the next modes about a higher shift
        values, vectors = _next_slice(K, M, values, vectors, n_modes)
    order = np.argsort(values)[:n_modes]
    values, vectors = values[order], vectors[:, order]
    if len(values) > SLICE_MODES:  # none missed between the slices: Sylvester's count
        top = values[-1] + 1e-9 * abs(values[-1])
        _, below = factor(K - top * M)
        if below is not None and below != len(values):
            raise ModelError(f"reduce: the spectrum slices found {len(values)} modes up to "
                             f"{np.sqrt(max(top, 0)) / (2 * np.pi):.6g} Hz, the inertia counts "
                             f"{below}; give fewer modes or report the structure")
    return values, vectors


def _nearest(K, M, sigma, lu, k):
    """The ``k`` eigenpairs nearest ``sigma`` by shift-invert Lanczos on ``lu``."""
    import scipy.sparse.linalg

    n = K.shape[0]
    operator = scipy.sparse.linalg.LinearOperator((n, n), matvec=lu.solve, dtype=float)
    mu, phi = scipy.sparse.linalg.eigsh(K, k, M, sigma=sigma, which="LM", OPinv=operator,
                                        ncv=min(n, max(2 * k + 1, 20)))
    return mu, phi


def _next_slice(K, M, values, vectors, n_modes):
    """The found modes and the next slice's above them: the shift a slice's width (from
    the last one's spread) above the highest found, lowered until the slice reaches
    down to it (no gap)."""
    low = values.max()
    spread = low - np.sort(values)[max(len(values) - SLICE_MODES, 0)]
    k = min(SLICE_MODES, K.shape[0] - len(values))
    step = max(spread, 1e-6 * abs(low)) * 0.5
    for _ in range(20):
        sigma = low + step
        lu, _ = factor(K - sigma * M)
        mu, phi = _nearest(K, M, sigma, lu, k)
        if mu.min() <= low * (1 + 1e-9) or len(values) + np.sum(mu > low) >= K.shape[0]:
            new = mu > low * (1 + 1e-9)
            if not np.any(new):
                step *= 2
                continue
            return np.concatenate([values, mu[new]]), np.hstack([vectors, phi[:, new]])
        step /= 2
    raise ModelError("reduce: the spectrum slices did not close (no shift reached the modes "
                     f"above {np.sqrt(max(low, 0)) / (2 * np.pi):.6g} Hz)")


def _positive(value, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.number)) \
            or not np.isfinite(value) or value <= 0:
        raise ModelError(f"{key}: must be a number > 0 (Hz), got {shown(value)}")
    return float(value)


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
           margin: float = MODE_MARGIN) -> Structure:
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
        A ``matrices`` structure, dense or sparse (:func:`hexlin.structure.matrices`).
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
    Structure

    Examples
    --------
    >>> from hexlin.structure import reduce
    >>> from hexlin.structure.examples import panel
    >>> reduce(panel(), n_modes=20).n
    20
    """
    if not isinstance(structure, Structure) or structure.kind != "matrices":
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
                   margin) -> Structure:
    """The Craig-Bampton form (see :func:`reduce`)."""
    import scipy.sparse

    M, K = _sparse(structure.M), _sparse(structure.K)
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


__all__ = ["factor", "lowest_modes", "reduce"]
