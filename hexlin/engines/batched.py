"""Batched evaluation of linear models stacked along a leading design axis.

The arrays of :func:`hexlin.engines.ideal.assemble` (``M, C, K, B, Wq, Wv, Wa``, leading
axis N) evaluated for all designs at once: batched generalised eigenproblems (Cholesky of
M, then ``eigh``), the high-frequency limits ``Wa M^-1 B``, the first-order form, and H
by partial fractions (as ``LinearModel.transfer_matrix``'s modal evaluation) or by a
batched direct solve.
"""

from __future__ import annotations

import numpy as np

from .linalg import MODAL_CONDITION_LIMIT, MODAL_SPREAD_LIMIT
from .model import LinearModel


def modes_hf(M, K, B, Wa):
    """Batched natural frequencies (Hz) and high-frequency limits.

    The generalised eigenproblem ``K v = w^2 M v`` through ``M = L L^T``: the
    eigenvalues of ``L^-1 K L^-T`` (``eigh``); the limit of H is ``Wa M^-1 B``.

    Parameters
    ----------
    M, K : ndarray, shape (N, n, n)
        Positive definite mass and symmetric stiffness matrices.
    B : ndarray, shape (N, n, 6)
    Wa : ndarray, shape (N, 6, n)

    Returns
    -------
    frequencies_hz : ndarray, shape (N, n)
    limit : ndarray, shape (N, 6, 6)
    """
    return _modes_hf(M, K, B, Wa)[1:3]


def _modes_hf(M, K, B, Wa):
    """:func:`modes_hf` with the eigenvalues ``w2`` (rad^2/s^2) and the Cholesky factor."""
    chol = np.linalg.cholesky(M)
    inv = np.linalg.inv(chol)
    A = inv @ K @ np.swapaxes(inv, 1, 2)
    w2 = np.linalg.eigvalsh((A + np.swapaxes(A, 1, 2)) / 2)
    freq = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    limit = Wa @ np.linalg.solve(M, B)
    return w2, freq, limit, chol


def batch_response(arrays, frequency_hz, columns=None):
    """Payload motion and base wrench per unit payload wrench of every design of a batch.

    ``Q = (s^2 M + s C + K)^-1 B`` and ``W(s) Q`` with ``W(s) = Wq + s Wv + s^2 Wa``,
    one batched solve over designs and frequencies.

    Parameters
    ----------
    arrays : dict
        Of :func:`assemble` (``M, C, K, B, Wq, Wv, Wa``, leading axis N).
    frequency_hz : array_like, shape (n_f,)
    columns : sequence of int, optional
        Payload wrench components (inputs) to keep, 0-5; default all six.

    Returns
    -------
    Q : ndarray, shape (N, n_f, n, m), complex
        Payload coordinates per unit input.
    base_wrench : ndarray, shape (N, n_f, 6, m), complex
        Base force and moment about G per unit input.
    """
    s = 2j * np.pi * np.asarray(frequency_hz, float)[None, :, None, None]
    B = arrays["B"] if columns is None else arrays["B"][..., list(columns)]
    M, C, K = (arrays[k][:, None] for k in ("M", "C", "K"))
    Q = np.linalg.solve(s * s * M + s * C + K, B[:, None].astype(complex))
    W = arrays["Wq"][:, None] + s * arrays["Wv"][:, None] + s * s * arrays["Wa"][:, None]
    return Q, W @ Q


def batch_first_order(arrays) -> tuple:
    """:func:`hexlin.engines.linalg.first_order` of every design of a batch at once.

    Parameters
    ----------
    arrays : dict
        Of :func:`assemble` (``M, C, K, B, Wq, Wv, Wa``, leading axis N).

    Returns
    -------
    A, B1, C1, D1 : ndarray
        Shapes (N, 2n, 2n), (N, 2n, 6), (N, 6, 2n), (N, 6, 6).
    """
    M, C, K, B, Wq, Wv, Wa = (np.asarray(arrays[k], float)
                              for k in ("M", "C", "K", "B", "Wq", "Wv", "Wa"))
    N, n = M.shape[:2]
    sol = np.linalg.solve(M, np.concatenate([K, C, B], axis=2))
    MK, MC, MB = sol[..., :n], sol[..., n:2 * n], sol[..., 2 * n:]
    A = np.zeros((N, 2 * n, 2 * n))
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n], A[:, n:, n:] = -MK, -MC
    B1 = np.concatenate([np.zeros_like(MB), MB], axis=1)
    C1 = np.concatenate([Wq - Wa @ MK, Wv - Wa @ MC], axis=2)
    return A, B1, C1, Wa @ MB


def batch_transfer(arrays, frequency_hz) -> np.ndarray:
    """Base wrench per unit payload wrench of every design of a batch, by partial fractions.

    The first-order form of each design (as :func:`hexlin.engines.linalg.first_order`),
    its eigenvalues and eigenvectors in one batched call, and ``H(s) = C V (s -
    lambda)^-1 V^-1 B + D`` as one batched product over designs and frequencies, like
    ``LinearModel.transfer_matrix``'s modal evaluation; a design whose eigenvector
    matrix is ill-conditioned or whose poles spread too far (the limits of
    :mod:`hexlin.engines.linalg`) is solved directly (:func:`batch_response`).

    Parameters
    ----------
    arrays : dict
        Of :func:`assemble` (``M, C, K, B, Wq, Wv, Wa``, leading axis N).
    frequency_hz : array_like, shape (n_f,)

    Returns
    -------
    ndarray, shape (N, n_f, 6, 6), complex
    """
    A, B1, C1, D = batch_first_order(arrays)
    N, n = A.shape[0], A.shape[1] // 2
    poles, V = np.linalg.eig(A)
    size = np.abs(poles)
    spread = size.max(axis=1) / np.where(size > 0, size, np.inf).min(axis=1)
    with np.errstate(invalid="ignore"):
        good = (np.linalg.cond(V) <= MODAL_CONDITION_LIMIT) & ~(spread > MODAL_SPREAD_LIMIT)
    s = 2j * np.pi * np.asarray(frequency_hz, float)
    H = np.empty((N, len(s), D.shape[1], D.shape[2]), complex)
    if good.any():
        VinvB = np.linalg.solve(V[good], B1[good].astype(complex))
        CV = C1[good] @ V[good]                                     # (g, 6, 2n)
        g = CV.shape[0]
        # residues of each pole as rows, the feedthrough D as one more row against a
        # column of ones: one (n_f x (2n + 1)) @ ((2n + 1) x 36) BLAS product per design
        # (numpy's stacked complex matmul is not BLAS, 2.5x slower)
        rows = np.empty((g, 2 * n + 1, D.shape[1] * D.shape[2]), complex)
        rows[:, :-1] = np.einsum("gik,gkj->gkij", CV, VinvB).reshape(g, 2 * n, -1)
        rows[:, -1] = D[good].reshape(g, -1)
        R = np.ones((g, len(s), 2 * n + 1), complex)
        np.divide(1.0, s[None, :, None] - poles[good][:, None, :], out=R[:, :, :-1])
        out = H if good.all() else np.empty((g,) + H.shape[1:], complex)
        flat = out.reshape(g, len(s), -1)
        for k in range(g):
            np.matmul(R[k], rows[k], out=flat[k])
        if out is not H:
            H[good] = out
    if not good.all():
        H[~good] = batch_response({k: np.asarray(arrays[k])[~good] for k in
                                   ("M", "C", "K", "B", "Wq", "Wv", "Wa")}, frequency_hz)[1]
    return H


def linear_model_arrays(model: LinearModel):
    """The arrays of one LinearModel in the layout of :func:`assemble` (N = 1).

    Parameters
    ----------
    model : LinearModel

    Returns
    -------
    dict
    """
    return dict(M=model.M[None], C=model.C[None], K=model.K[None], B=model.B[None],
                Wq=model.Wq[None], Wv=model.Wv[None], Wa=model.Wa[None])


__all__ = ["batch_first_order", "batch_response", "batch_transfer", "linear_model_arrays",
           "modes_hf"]
