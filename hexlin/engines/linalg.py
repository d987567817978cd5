"""Linear algebra the engines share: the first-order form, balancing, modal and dense
solves, repeated-mode bases and the checks that decide between them."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..errors import ModelError

#: Largest condition number of the eigenvector matrix for the modal evaluation of H.
MODAL_CONDITION_LIMIT = 1e6
#: Largest ratio of the fastest to the slowest pole for the modal evaluation of H
#: (beyond it the partial fractions lose the slow poles' residues to round-off).
MODAL_SPREAD_LIMIT = 1e8
#: Above this many coordinates the fallback solves on the QZ form (O(n^2) a frequency)
#: instead of the dense second-order system (O(n^3), more robust to extreme damping).
DENSE_SOLVE_LIMIT = 80


def check_finite(value, name: str, what: str) -> None:
    """Raise a one-line ModelError if an assembled array overflowed.

    Parameters
    ----------
    value : array_like
        The array.
    name : str
        Its symbol (``K``).
    what : str
        What it is (``stiffness matrix``).
    """
    if not np.all(np.isfinite(value)):
        raise ModelError(f"{name}: the {what} overflows double precision (it has "
                         "non-finite entries); check the model for extreme values "
                         "(stiffness, damping, masses, lengths, positions)")


def pole_spread(poles) -> float:
    """``max |lambda| / min |lambda|`` over the nonzero poles (1 if there are none).

    Parameters
    ----------
    poles : array_like
        Eigenvalues of the first-order system.

    Returns
    -------
    float
    """
    size = np.abs(np.asarray(poles))
    size = size[size > 0]
    return float(size.max() / size.min()) if size.size else 1.0

#: The arrays every linear model must hold finite, and what they are.

def balance(A, B, C):
    """``A, B, C`` of the same state space after a diagonal similarity that balances ``A``.

    ``scipy.linalg.matrix_balance`` (no permutation) scales the states by powers of two,
    so H is unchanged to round-off. A flexible structure's stiff, light interface nodes
    put poles decades above the isolator's; unscaled, the eigenvector matrix of such a
    coupled system is ill-conditioned (3e7 on the 234-DOF example panel, 1e4 balanced)
    and the partial fractions would be refused.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    C : ndarray, shape (p, n)

    Returns
    -------
    tuple of ndarray
        ``(A_b, B_b, C_b)`` with ``A_b = T^-1 A T``, ``B_b = T^-1 B``, ``C_b = C T``.
    """
    A, (scale, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A, B / scale[:, None], C * scale[None, :]


def lu_solve_condition(V, B):
    """``(V^-1 B, rcond)``: one LU factorisation gives the solve and LAPACK's estimate
    of the reciprocal condition number of ``V`` in the 1-norm (``gecon``).

    Parameters
    ----------
    V : ndarray, shape (n, n)
        The matrix (complex).
    B : ndarray, shape (n, m)
        Right-hand sides.

    Returns
    -------
    X : ndarray, shape (n, m), or None
        None when the factorisation or the estimate fails or ``V`` is singular.
    rcond : float
        The reciprocal condition estimate (0 when ``X`` is None).
    """
    try:
        lu, piv = scipy.linalg.lu_factor(V, check_finite=False)
    except (ValueError, np.linalg.LinAlgError):
        return None, 0.0
    gecon, = scipy.linalg.get_lapack_funcs(("gecon",), (lu,))
    rcond, info = gecon(lu, np.linalg.norm(V, 1), norm="1")
    if info != 0 or rcond == 0:
        return None, 0.0
    return scipy.linalg.lu_solve((lu, piv), B, check_finite=False), float(rcond)


def modal_solve(V, B, checked: bool = True):
    """``V^-1 B`` for a partial-fraction form, or None when ``V`` is ill-conditioned.

    One LU factorisation gives the solve and LAPACK's estimate of the condition number
    of ``V`` in the 1-norm (``gecon``, O(n^2) after the factorisation, where a singular-value
    decomposition would cost as much as the eigenproblem itself), compared against
    :data:`MODAL_CONDITION_LIMIT`.

    Parameters
    ----------
    V : ndarray, shape (n, n)
        Eigenvector matrix (complex).
    B : ndarray, shape (n, m)
        Right-hand sides.
    checked : bool
        Refuse an ill-conditioned ``V`` (default). False: no limit; the rows of ``V``
        and ``B`` (the states) are first scaled to a largest entry of one, the
        equilibration that balancing gives, and the caller measures the result's
        accuracy (None only for a singular ``V``).

    Returns
    -------
    ndarray, shape (n, m), or None
    """
    limit = MODAL_CONDITION_LIMIT if checked else None
    if limit is None:
        scale = np.abs(V).max(axis=1)
        if not np.all(scale > 0):
            return None
        V, B = V / scale[:, None], B / scale[:, None]
    X, rcond = lu_solve_condition(V, B)
    if X is None or (limit is not None and not rcond * limit >= 1):
        return None
    return X


#: Below this bound on ``|H|`` (see :meth:`LinearModel._modal_bound`) a modal evaluation
#: cannot have overflowed, and H is not scanned for non-finite values.
_FINITE_BOUND = 1e300


def _all_finite(Y) -> bool:
    """``np.all(np.isfinite(Y))``; a contiguous complex array is read as its floats
    (a third of the time of the complex test)."""
    if np.iscomplexobj(Y) and Y.flags.c_contiguous:
        Y = Y.view(Y.real.dtype)
    return bool(np.isfinite(Y).all())


def _merged_groups(groups, n_poles: int, p: int) -> list:
    """Column groups of :meth:`LinearModel._prepared` that share a power of s, merged.

    Each group is ``(columns, shift, powers, coefficients)`` with coefficient rows
    ``[residues (n_poles rows), one row per power]`` and columns ``(p, len(columns))``
    flattened. Groups of one shift become one, over their columns in ascending order
    with the union of their powers (zero rows where a group has none): one basis and
    one matrix product for them, written without strides. The zero terms add nothing.
    """
    by_shift: dict = {}
    for group in groups:
        by_shift.setdefault(group[1], []).append(group)
    merged = []
    for shift, parts in by_shift.items():
        if len(parts) == 1:
            merged.append(parts[0])
            continue
        cols = np.sort(np.concatenate([part[0] for part in parts]))
        powers = sorted({power for part in parts for power in part[2]})
        dtype = np.result_type(*[part[3] for part in parts])
        coefs = np.zeros((n_poles + len(powers), p, len(cols)), dtype)
        for part_cols, _, part_powers, part_coefs in parts:
            where = np.searchsorted(cols, part_cols)
            block = part_coefs.reshape(len(part_coefs), p, len(part_cols))
            rows = list(range(n_poles)) + [n_poles + powers.index(x) for x in part_powers]
            for row, values in zip(rows, block):
                coefs[row][:, where] = values
        merged.append((cols, shift, powers, coefs.reshape(len(coefs), -1)))
    return merged


def first_order(M, C, K, B, Wq, Wv, Wa):
    """The first-order form ``x' = A x + B1 w``, ``y = C1 x + D1 w`` with ``x = [q, q']``.

    Every argument may carry the same leading axis (a batch of systems).

    Parameters
    ----------
    M, C, K : ndarray, shape (..., n, n)
        Mass, damping and stiffness matrices (M invertible).
    B : ndarray, shape (..., n, m)
        Input map.
    Wq, Wv, Wa : ndarray, shape (..., p, n)
        Output maps of ``q``, ``q'`` and ``q''``.

    Returns
    -------
    A, B1, C1, D1 : ndarray
        ``D1 = Wa M^-1 B`` is the feedthrough, the exact limit of H as f -> infinity.
    """
    n = M.shape[-1]
    m = B.shape[-1]
    lead = M.shape[:-2]
    Minv = np.linalg.solve(M, np.concatenate([K, C, B], axis=-1))
    Minv_K, Minv_C, Minv_B = (Minv[..., :n], Minv[..., n:2 * n],
                              Minv[..., 2 * n:2 * n + m])
    A = np.zeros((*lead, 2 * n, 2 * n))
    A[..., :n, n:] = np.eye(n)
    A[..., n:, :n], A[..., n:, n:] = -Minv_K, -Minv_C
    B1 = np.concatenate([np.zeros((*lead, n, m)), Minv_B], axis=-2)
    C1 = np.concatenate([Wq - Wa @ Minv_K, Wv - Wa @ Minv_C], axis=-1)
    return A, B1, C1, Wa @ Minv_B


def dynamic_solve(M, C, K, B, s):
    """``X = (s^2 M + s C + K)^-1 B`` for each Laplace variable in ``s`` (batched).

    Parameters
    ----------
    M, C, K : ndarray, shape (n, n)
    B : ndarray, shape (n, m)
    s : array_like, shape (n_f,)
        Complex Laplace variables (``2 j pi f``).

    Returns
    -------
    ndarray, shape (n_f, n, m), complex
    """
    s = np.atleast_1d(np.asarray(s))[:, None, None]
    Z = s ** 2 * M + s * C + K
    return np.linalg.solve(Z, np.broadcast_to(B.astype(complex), (len(Z), *B.shape)))


#: Natural frequencies this close (relative, in omega^2) form one repeated mode.
REPEATED_MODE_RTOL = 1e-6


def canonical_basis(w2: np.ndarray, vectors: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Rotate every set of repeated modes to a basis that does not depend on round-off.

    Within a repeated eigenvalue any basis is valid, and the solver returns an arbitrary
    one. Here each set of ``k`` modes is expressed so that it has unit entries on its
    ``k`` most independent coordinates (pivoted QR of the length-scaled vectors) and
    zeros on the others' pivots: for a symmetric hexapod, x with ry and y with rx, as in
    the paper's Table 4.

    Parameters
    ----------
    w2 : ndarray, shape (n,)
        Sorted eigenvalues (omega^2).
    vectors : ndarray, shape (n, n)
        Eigenvectors (columns).
    scale : ndarray, shape (n,)
        Coordinate scales (1 for translations, a length for rotations).

    Returns
    -------
    ndarray, shape (n, n)
    """
    vectors = np.array(vectors, dtype=float)
    top = max(float(np.max(np.abs(w2), initial=0.0)), 1e-300)
    j = 0
    while j < len(w2):
        k = j + 1
        while k < len(w2) and abs(w2[k] - w2[j]) <= REPEATED_MODE_RTOL * max(abs(w2[j]),
                                                                          1e-12 * top):
            k += 1
        if k - j > 1:
            block = vectors[:, j:k]
            scaled = scale[:, None] * block
            _, _, pivots = scipy.linalg.qr(scaled.T, pivoting=True)
            pivots = np.sort(pivots[:k - j])
            block = block @ np.linalg.inv(scaled[pivots])
            # order: the mode with the first translation (x before y before z) first
            moves = np.abs(scale[:, None] * block) * (scale[:, None] == 1.0)
            key = [int(np.argmax(col)) if col.max() > 0 else len(scale) for col in moves.T]
            vectors[:, j:k] = block[:, np.argsort(key, kind="stable")]
        j = k
    return vectors


def normalise_modes(vectors: np.ndarray) -> np.ndarray:
    """Scale each column so that its largest entry is +1 (the mode sign convention).

    Parameters
    ----------
    vectors : ndarray, shape (k, n)

    Returns
    -------
    ndarray
    """
    vectors = vectors / np.abs(vectors).max(axis=0)
    for j in range(vectors.shape[1]):
        if vectors[np.abs(vectors[:, j]).argmax(), j] < 0:
            vectors[:, j] *= -1
    return vectors

