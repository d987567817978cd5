"""The sparse numerics of a finite-element structure's reduction
(:func:`hexlin.structure.reduce`): its lowest modes by shift-invert Lanczos
(``scipy.sparse.linalg.eigsh``), in slices about rising shifts.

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
from ..validation import number
from .convergence import MODE_MARGIN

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
        top = number(band_top_hz, "reduce.band_top_hz", strict=True) * margin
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


__all__ = ["factor", "lowest_modes"]
