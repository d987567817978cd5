"""Gyroscopic eigenproblems: the undamped natural frequencies and modes of
``M q'' + G q' + K q = 0`` for a batch of skew-symmetric ``G``.

In the modes at rest (``Phi^T M Phi = I``, ``Phi^T K Phi = W^2``) the first-order matrix
is a real skew-symmetric ``S`` per speed, whose eigenvalues ``+- i sigma`` are the
gyroscopic natural frequencies: :func:`skew_frequencies` and :func:`skew_modes` solve it
for a whole batch of speeds at once (a real problem of half the size) and
:func:`gyroscopic_modes` builds it from ``M``, ``K`` and ``G``. The closed form of a term
of rank two is in :mod:`hexlin.engines.rank_two`; the model-facing functions (over speed,
crossings, whirl) are in :mod:`hexlin.engines.spinning`.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError


#: A modal coordinate whose gyroscopic coupling is below this fraction of the largest
#: is decoupled from the speed: its frequency and shape are those at rest.
DECOUPLED_RTOL = 1e-13

#: Batches of fewer speeds take the frequencies from a Hermitian eigensolver per speed
#: (:func:`gyroscopic_modes`), larger ones from the batched :func:`skew_frequencies`.
SMALL_BATCH = 32

#: Two frequencies of one speed closer than this (relative) leave the mode vectors of
#: either poorly determined by the half-size problem of :func:`skew_modes`: that speed's
#: vectors come from the Hermitian eigensolver of ``i S``.
CLUSTER_RTOL = 1e-8


def _skew_tridiagonal(S: np.ndarray, reflectors: bool = False):
    """Subdiagonal ``t`` of a tridiagonal matrix ``T = P^T S P`` orthogonally similar to
    each real skew-symmetric ``S`` (Householder reflections, the whole batch at once).

    Parameters
    ----------
    S : ndarray, shape (b, m, m)
    reflectors : bool
        Also return the reflections ``H_k = I - beta_k v_k v_k^T`` (on rows ``k + 1:``),
        ``P = H_0 H_1 ... H_{m-3}``.

    Returns
    -------
    t : ndarray, shape (b, m - 1)
        ``T[i + 1, i] = t[i] = -T[i, i + 1]``, every other entry of ``T`` zero.
    steps : list of (v, beta)
        Only with ``reflectors``: ``v`` shape (b, m - k - 1), ``beta`` shape (b,).
    """
    A = np.array(S, dtype=float)
    b, m = A.shape[:2]
    t = np.empty((b, max(m - 1, 0)))
    steps = []
    for k in range(m - 2):
        x = A[:, k + 1:, k]
        norm = np.sqrt(np.einsum("bi,bi->b", x, x))
        alpha = np.copysign(norm, -x[:, 0])
        v = x.copy()
        v[:, 0] -= alpha
        # H = I - beta v v^T maps x to alpha e_1; for skew B, H B H = B + beta (v u^T - u v^T)
        # with u = B v (v^T B v = 0)
        denominator = norm * (norm + np.abs(x[:, 0]))
        beta = np.divide(1.0, denominator, out=np.zeros_like(norm), where=denominator > 0)
        if reflectors:
            steps.append((v.copy(), beta))
        B = A[:, k + 1:, k + 1:]
        u = np.einsum("bij,bj->bi", B, v)
        v *= beta[:, None]
        B += v[:, :, None] * u[:, None, :] - u[:, :, None] * v[:, None, :]
        t[:, k] = alpha
    if m > 1:
        t[:, m - 2] = A[:, m - 1, m - 2]
    return (t, steps) if reflectors else t


def _bidiagonal(t: np.ndarray) -> np.ndarray:
    """``X = T[odd, even]`` of the skew tridiagonal ``T`` with subdiagonal ``t``: upper
    bidiagonal, diagonal ``t_0, t_2, ...``, superdiagonal ``-t_1, -t_3, ...``."""
    b, c = len(t), (t.shape[1] + 1) // 2
    X = np.zeros((b, c, c))
    j = np.arange(c)
    X[:, j, j] = t[:, 0::2]
    X[:, j[:-1], j[1:]] = -t[:, 1::2]
    return X


def skew_frequencies(S: np.ndarray) -> np.ndarray:
    """The moduli ``sigma`` of the eigenvalues ``+- i sigma`` of real skew-symmetric ``S``.

    ``S`` is reduced to a skew tridiagonal ``T`` (:func:`_skew_tridiagonal`); reordered
    even/odd, ``T = [[0, -X^T], [X, 0]]`` with ``X`` upper bidiagonal (:func:`_bidiagonal`),
    so the ``sigma`` are the singular values of the half-size ``X``. Backward stable like
    a Hermitian eigensolver of ``i S`` (absolute error of the order of round-off times
    ``|S|``), at the cost of a real problem of half the size.

    Parameters
    ----------
    S : ndarray, shape (b, 2 c, 2 c)
        Real skew-symmetric, even size.

    Returns
    -------
    ndarray, shape (b, c)
        Ascending.
    """
    b, m = S.shape[:2]
    if m == 0:
        return np.zeros((b, 0))
    X = _bidiagonal(_skew_tridiagonal(S))
    return np.sort(np.linalg.svd(X, compute_uv=False), axis=1)


def skew_modes(S: np.ndarray):
    """``sigma`` and eigenvectors ``z`` (``S z = i sigma z``) of real skew-symmetric ``S``.

    With ``T = P^T S P = [[0, -X^T], [X, 0]]`` (even/odd order, :func:`skew_frequencies`)
    and ``X^T X p = sigma^2 p`` (a real symmetric problem of half the size), ``u = X p /
    sigma`` and ``sigma = |X p|`` (accurate to the square of ``p``'s error, where
    ``sigma^2`` alone would lose small ``sigma`` to round-off of the largest), the
    eigenvector of ``T`` is ``p`` on the even and ``-i u`` on the odd rows, and that of
    ``S`` is ``P`` times it.

    Parameters
    ----------
    S : ndarray, shape (b, 2 c, 2 c)
        Real skew-symmetric, even size.

    Returns
    -------
    sigma : ndarray, shape (b, c)
        In the order of ``sigma^2`` from the half-size problem: ascending but for
        round-off between frequencies that nearly coincide.
    z : ndarray, shape (b, 2 c, c), complex
        Column ``k`` of unit norm belongs to ``sigma[:, k]``.
    residual : ndarray, shape (b,)
        Largest ``|S z - i sigma z| / |S|`` of each case (``|S|`` its largest entry).
    """
    b, m = S.shape[:2]
    c = m // 2
    t, steps = _skew_tridiagonal(S, reflectors=True)
    X = _bidiagonal(t)
    p = np.linalg.eigh(np.swapaxes(X, 1, 2) @ X)[1]      # ascending sigma^2
    Xp = X @ p
    sigma = np.sqrt(np.sum(Xp ** 2, axis=1))
    # z = P (a - i b): a = p on the even rows, b = u on the odd ones, both real
    Y = np.zeros((b, m, 2 * c))
    Y[:, 0::2, :c] = p
    Y[:, 1::2, c:] = Xp / np.where(sigma > 0, sigma, 1.0)[:, None, :]
    for k in reversed(range(len(steps))):
        v, beta = steps[k]
        block = Y[:, k + 1:]
        block -= (beta[:, None] * v)[:, :, None] * np.einsum("bi,bik->bk", v, block)[:, None, :]
    Y /= np.sqrt(2.0)
    # S z - i sigma z = (S a - sigma b) - i (S b + sigma a)
    SY = S @ Y
    a, bb = Y[:, :, :c], Y[:, :, c:]
    r2 = (np.sum((SY[:, :, :c] - sigma[:, None, :] * bb) ** 2, axis=1)
          + np.sum((SY[:, :, c:] + sigma[:, None, :] * a) ** 2, axis=1))
    residual = (np.sqrt(r2.max(axis=1))
                / np.maximum(np.abs(S).max(axis=(1, 2)), np.finfo(float).tiny))
    z = a - 1j * bb
    return sigma, z, residual


def _rest_modes(M, K):
    """``W`` (rad/s, ascending) and ``Phi`` (``Phi^T M Phi = I``, ``Phi^T K Phi = W^2``).

    Raises
    ------
    ModelError
        Unless ``M`` and ``K`` are positive definite.
    """
    import scipy.linalg

    message = ("K: the gyroscopic modes need a positive definite mass and stiffness (a "
               "free rigid-body motion has no natural frequency)")
    try:
        np.linalg.cholesky(K)
        w2, Phi = scipy.linalg.eigh(K, M)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
        raise ModelError(message) from None
    if not np.all(w2 > 0):
        raise ModelError(message)
    return np.sqrt(w2), Phi


def _coupled(size: np.ndarray):
    """The modes at rest a gyroscopic term couples (``live``) and the others (``rest``),
    from the largest ``|Phi^T G Phi|`` of each column (:data:`DECOUPLED_RTOL`)."""
    coupled = size > DECOUPLED_RTOL * size.max() if len(size) else size > 0
    if len(size) and not size.max() > 0:
        coupled[:] = False
    return np.flatnonzero(coupled), np.flatnonzero(~coupled)


def _skew_system(W, g):
    """``S = [[0, W], [-W, -g]]`` for each ``g`` of a batch, shape (b, 2 c, 2 c)."""
    b, c = g.shape[:2]
    S = np.zeros((b, 2 * c, 2 * c))
    S[:, :c, c:] = np.diag(W)
    S[:, c:, :c] = -np.diag(W)
    S[:, c:, c:] = -g
    return S


def _hermitian_modes(S, vectors: bool):
    """``omega`` (ascending) and the vectors ``z`` of ``S z = i omega z`` from the
    Hermitian eigensolver of ``i S``: its eigenvalue ``mu`` is ``lambda = -i mu`` of ``S``,
    and the ``c`` negative ones are ``+i omega`` (ascending omega = descending mu)."""
    c = S.shape[1] // 2
    if not vectors:
        return -np.linalg.eigvalsh(1j * S)[:, c - 1::-1]
    mu, Z = np.linalg.eigh(1j * S)
    return -mu[:, c - 1::-1], Z[:, :, c - 1::-1]


def _with_decoupled(omega_live, eta_live, live, rest, W, Phi, vectors: bool):
    """The frequencies (Hz, ascending) of the coupled modes and of the decoupled ones (at
    rest), and the shapes ``Phi eta`` of both in the same order (unit energy norm)."""
    b, n = len(omega_live), len(W)
    omega = np.concatenate([omega_live, np.broadcast_to(W[rest], (b, len(rest)))], axis=1)
    if not vectors:
        return np.sort(omega, axis=1) / (2 * np.pi)
    c = len(live)
    # Phi[:, live] eta_live as two real products, every mode of every speed a column
    coupled = np.zeros((b, n, 0))
    if c:
        E = eta_live.transpose(1, 0, 2).reshape(c, b * c)
        P = Phi[:, live]
        coupled = ((P @ E.real) + 1j * (P @ E.imag)).reshape(n, b, c).transpose(1, 0, 2)
    decoupled = np.broadcast_to(Phi[:, rest] / (np.sqrt(2.0) * W[rest]), (b, n, len(rest)))
    shapes = np.concatenate([coupled, decoupled], axis=2)
    order = np.argsort(omega, axis=1, kind="stable")
    if np.any(order != np.arange(n)):
        omega = np.take_along_axis(omega, order, axis=1)
        shapes = np.take_along_axis(shapes, order[:, None, :], axis=2)
    return omega / (2 * np.pi), shapes


def gyroscopic_modes(M, K, G, vectors: bool = False):
    """Undamped natural frequencies of ``M q'' + G q' + K q = 0`` for a batch of ``G``.

    In the modes at rest (``Phi^T M Phi = I``, ``Phi^T K Phi = W^2``, one generalised
    eigenproblem) and ``z = [W eta, eta']`` with ``q = Phi eta`` the first-order matrix
    is real skew-symmetric, ``S = [[0, W], [-W, -Phi^T G Phi]]``: its eigenvalues are
    ``+- i omega`` by construction, and the ``omega`` of every speed come from one
    batched reduction (:func:`skew_frequencies`; fewer than :data:`SMALL_BATCH` speeds:
    the Hermitian eigensolver of ``i S`` at each). Modes at rest that no ``G`` of the
    batch couples (rows of ``Phi^T G Phi`` below :data:`DECOUPLED_RTOL` of its largest
    entry: the axial and torsion modes about the spin axis of a symmetric isolator) keep
    their frequency and shape at every speed and are left out of the eigenproblem, which
    is then smaller. The mode vectors come from the same reduction (:func:`skew_modes`);
    at a speed where two frequencies nearly coincide (:data:`CLUSTER_RTOL`, e.g. the
    rocking pairs at rest), from the Hermitian eigensolver of ``i S``. A sweep in which
    ``G`` is proportional to the speed has a closed form
    (:func:`hexlin.engines.rank_two.proportional_modes`).

    Parameters
    ----------
    M, K : ndarray, shape (n, n)
        Symmetric positive definite mass and stiffness.
    G : ndarray, shape (n_s, n, n)
        Skew-symmetric gyroscopic matrices.
    vectors : bool
        Also return the mode vectors ``q`` (complex; the motion is ``Re(q e^{i omega t})``).

    Returns
    -------
    frequencies : ndarray, shape (n_s, n)
        ``omega / 2 pi`` (Hz), ascending.
    shapes : ndarray, shape (n_s, n, n), complex
        Only with ``vectors``: column ``k`` is the mode of ``frequencies[:, k]`` (unit
        energy norm, ``|W eta|^2 + |omega eta|^2 = 1``).
    """
    W, Phi = _rest_modes(M, K)
    return _modal_gyroscopic_modes(W, Phi, Phi.T @ G @ Phi, vectors)


def _modal_gyroscopic_modes(W, Phi, g, vectors: bool):
    """:func:`gyroscopic_modes` in the modes at rest (``g = Phi^T G Phi``)."""
    return _with_decoupled(*_modal_solution(W, g, vectors), W, Phi, vectors)


def _modal_solution(W, g, vectors: bool):
    """``(omega_live, eta_live, live, rest)`` of :func:`gyroscopic_modes` in the modes at
    rest: the frequencies (rad/s) and vectors of the coupled modes (``eta_live`` None
    without ``vectors``), and which modes at rest are coupled."""
    live, rest = _coupled(np.abs(g).max(axis=(0, 1)) if len(g) else np.zeros(len(W)))
    c, b = len(live), len(g)
    S = _skew_system(W[live], g[:, live][:, :, live])
    Z = None
    if not c:
        omega_live = np.zeros((b, 0))
    elif b < SMALL_BATCH:
        # a few speeds: one Hermitian eigensolve of i S each costs less than the batched
        # reduction's fixed cost
        omega_live = _hermitian_modes(S, vectors)
        if vectors:
            omega_live, Z = omega_live
    elif vectors:
        omega_live, Z, residual = skew_modes(S)
        # a cluster (or two frequencies out of order by round-off), or a poor vector
        again = (_clustered(omega_live) | ~(residual <= 1e3 * np.finfo(float).eps * c))
        if again.any():
            omega_live[again], Z[again] = _hermitian_modes(S[again], True)
    else:
        omega_live = skew_frequencies(S)
    # z = [W eta, eta'] of unit norm: unit energy
    eta_live = None if Z is None else Z[:, :c] / W[live][None, :, None]
    return omega_live, eta_live, live, rest


def _clustered(omega):
    """Speeds (rows) with two frequencies closer than :data:`CLUSTER_RTOL` (or out of
    order by round-off)."""
    return np.any(np.diff(omega, axis=1) <= CLUSTER_RTOL * omega[:, 1:], axis=1)


__all__ = ["CLUSTER_RTOL", "DECOUPLED_RTOL", "SMALL_BATCH", "gyroscopic_modes",
           "skew_frequencies", "skew_modes"]
