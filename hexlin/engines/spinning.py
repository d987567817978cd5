"""The modes of a spinning model: gyroscopic eigenproblems, Campbell data and whirl.

At speed the undamped model ``M q'' + Omega G q' + K q = 0`` (``G`` skew-symmetric,
:func:`hexlin.engines.rotors.gyroscopic_matrix`) has purely imaginary eigenvalues. In the
modes at rest it becomes a real skew-symmetric matrix ``S`` per speed, whose eigenvalues
``i sigma`` are the gyroscopic natural frequencies: :func:`skew_frequencies` and
:func:`skew_modes` solve it for a whole batch of speeds at once (a real problem of half the
size), :func:`gyroscopic_modes` and :func:`spinning_modes` build it from a model,
:func:`harmonic_speeds` finds where a harmonic line ``h * speed`` meets a mode, and
:func:`whirl_labels` tells forward from backward whirl.

A sweep of every rotor's speed (or of one, the others at rest) has ``G = Omega G_1``; one
rotor, or any number of rigid ones in the payload (their momenta add up to one ``h``),
makes ``G_1`` of rank two, ``a b^T - b a^T`` in the modes at rest. The determinant of
``W^2 - omega^2 + i omega Omega (a b^T - b a^T)`` is then ``det(W^2 - omega^2)`` times a
scalar: :func:`proportional_modes` counts the frequencies below any ``omega`` from a 2 x 2
matrix, finds each as a root by Laguerre's method (every mode of every speed at once,
starting from a table of the speed-free part) and has the mode vectors in closed form;
:func:`campbell_modes` takes the whirl from them without the model's coordinates.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ModelError
from ..kinematics import skew
from .rotors import gyroscopic_matrix, rotor_coordinates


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
    ``G`` is proportional to the speed has a closed form (:func:`proportional_modes`).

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


#: A gyroscopic matrix (in the modes at rest it couples) within this fraction of its
#: largest entry of a matrix of rank two takes the closed form of :func:`proportional_modes`
#: (one rotor, or any number of rigid rotors in the payload: their momenta add up to one
#: ``h``, and ``[h x]`` has rank two).
RANK_TWO_RTOL = 1e-13

#: Sweeps of fewer turning speeds than this take the eigensolvers of
#: :func:`gyroscopic_modes` even with a term of rank two: the closed form's fixed cost (its
#: table, :func:`_tabled_starts`) is more than theirs on a few speeds.
CLOSED_FORM_BATCH = 128


def _rank_two(g: np.ndarray):
    """``(a, b)`` with ``g = a b^T - b a^T`` for real skew ``g`` of rank two (to
    :data:`RANK_TWO_RTOL` of its largest entry), else None."""
    if len(g) < 2:
        return None
    U = np.linalg.eigh(g.T @ g)[1][:, -2:]          # the range of g: its top pair
    beta = U[:, 0] @ g @ U[:, 1]                    # g = beta (u0 u1^T - u1 u0^T)
    scale = math.sqrt(abs(beta))
    a, b = math.copysign(scale, beta) * U[:, 0], scale * U[:, 1]
    if np.abs(g - np.outer(a, b) + np.outer(b, a)).max() > RANK_TWO_RTOL * np.abs(g).max():
        return None
    return a, b


def _secular(W2, g2, ab2, x, s2, derivatives: bool = True):
    """For flat ``x`` (squared frequencies) and ``s2`` (squared speeds): ``f = 1 - x
    Omega^2 u(x)``, ``u = x sum_{k<l} g_kl^2 q_k q_l`` (``q = 1 / (W^2 - x)``), and either
    the number of natural frequencies below ``sqrt(x)`` or (``derivatives``) the
    logarithmic derivatives ``G = p'/p``, ``H = -G'`` of ``p(x) = det(W^2 - x) f``
    (:func:`_rank_two_frequencies`) and the sign of ``p``."""
    add = np.add.reduce
    with np.errstate(divide="ignore", invalid="ignore"):   # a root at a pole: nan, kept
        q = 1.0 / (W2[:, None] - x)                                      # (c, len(x))
        gq = g2 @ q
        R = 0.5 * np.einsum("ij,ij->j", gq, q)
        f = 1.0 - x * s2 * R
        if not derivatives:
            return f, add(q < 0, axis=0) + np.where(f >= 0, 0, np.where(ab2 @ q > 0, 1, -1))
        qq = q * q
        R1 = np.einsum("ij,ij->j", gq, qq)                               # R'
        R2 = 2 * np.einsum("ij,ij,ij->j", gq, qq, q) + np.einsum("ij,ij->j", g2 @ qq, qq)
        Gf = -s2 * (R + x * R1) / f                                     # f'/f
        G = Gf - add(q, axis=0)
        H = Gf * Gf + s2 * (2 * R1 + x * R2) / f + add(qq, axis=0)
    # the sign of p = det(W^2 - x) f: one between two roots
    side = np.sign(f) * (1 - 2 * (add(q < 0, axis=0) % 2))
    return f, side, G, H


#: Relative distances from each frequency at rest of the table of
#: :func:`_tabled_starts` (towards the pole, where ``u`` varies fastest).
NEAR_POLE = np.geomspace(1e-12, 0.3, 40)


def _bounds(W2, g, omega):
    """Squared frequencies below and above every natural frequency at each speed: ``Q(x)``
    is definite there (``|x Omega y^H i g y| <= x |Omega| |g|_2 |y|^2``)."""
    # |a b^T - b a^T|_2 = sqrt(|a|^2 |b|^2 - (a . b)^2), g = a b^T - b a^T
    half = 0.5 * np.abs(omega) * math.sqrt(max(0.5 * np.sum(g * g), 0.0))
    bottom = (W2[0] / (half + np.sqrt(half ** 2 + W2[0])) * (1 - 1e-12)) ** 2
    top = ((half + np.sqrt(half ** 2 + W2[-1])) * (1 + 1e-12)) ** 2
    return bottom, top


def _tabled_starts(W2, g2, omega, bottom, top):
    """Starting points from a table of ``u`` (:func:`_secular`, independent of the
    speed): the roots of ``u(x) = 1 / Omega^2`` in each cell of a grid between the poles
    ``W^2`` (log-spaced, and dense towards each pole), by linear interpolation. Returns
    ``(speed, x, below)`` of every root found, by speed and then ``x``, with ``below`` the
    sign of ``f`` at the cell's lower end: ``x`` is below the root where ``f(x)`` has it.
    A speed with as many roots found as frequencies has each in a cell of its own (the
    polynomial ``p`` has that many roots, all real; a cell without a pole in it has one
    sign of ``det(W^2 - x)``)."""
    poles = np.unique(W2)
    low, high = bottom.min(), top.max()
    near = np.concatenate([(poles[:, None] * (1 - NEAR_POLE)).ravel(),
                           (poles[:, None] * (1 + NEAR_POLE)).ravel()])
    grid = np.sort(np.concatenate([np.exp(np.linspace(math.log(low), math.log(high), 600)),
                                   [low, high], near[(near > low) & (near < high)]]))
    with np.errstate(divide="ignore", invalid="ignore"):
        q = 1.0 / (W2[:, None] - grid)
        u = 0.5 * grid * np.einsum("ij,ij->j", g2 @ q, q)
    side = np.searchsorted(poles, grid)
    cell = np.flatnonzero((side[1:] == side[:-1]) & np.isfinite(u[1:]) & np.isfinite(u[:-1]))
    ua, ub = u[cell], u[cell + 1]
    t = 1.0 / (omega * omega)
    order = np.argsort(t)
    start = np.searchsorted(t[order], np.minimum(ua, ub), side="left")
    stop = np.searchsorted(t[order], np.maximum(ua, ub), side="left")
    counts = stop - start
    which = np.repeat(np.arange(len(cell)), counts)
    speed = order[np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
                  + np.repeat(start, counts)]
    i = cell[which]
    x = grid[i] + (t[speed] - u[i]) * (grid[i + 1] - grid[i]) / (u[i + 1] - u[i])
    by = np.argsort(speed, kind="stable")        # the cells, and so x, ascending already
    return speed[by], x[by], np.sign(t[speed] - u[i])[by]


def _bracketed_starts(W2, g2, ab2, W, omega, bottom, top):
    """Starting points of known side for every mode of each speed: the count at the
    bounds and between the frequencies at rest, then bisection by the count."""
    c, n_s = len(W), len(omega)
    distinct = np.flatnonzero(W[1:] - W[:-1] > 1e-8 * W[1:])
    between = W[distinct] * W[distinct + 1]                  # (W_k W_k+1)^2 in lambda
    points = np.column_stack([bottom, np.broadcast_to(between, (n_s, len(between))), top])
    s2 = np.broadcast_to((omega * omega)[:, None], points.shape).ravel()
    counted = _secular(W2, g2, ab2, points.ravel(), s2, False)[1].reshape(points.shape)
    counted[:, 0], counted[:, -1] = 0, c
    # per mode j: the highest point with at most j below, the lowest with more than j
    j = np.arange(c)
    below = np.sum(counted[:, None, :] <= j[None, :, None], axis=2) - 1   # (n_s, c)
    lo = np.take_along_axis(points, below, axis=1)
    hi = np.take_along_axis(points, below + 1, axis=1)
    n_lo = np.take_along_axis(counted, below, axis=1)
    n_hi = np.take_along_axis(counted, below + 1, axis=1)
    sense = np.where(n_lo == j, 1, np.where(n_hi == j + 1, -1, 0)).ravel()
    x = np.where(n_lo == j, lo, np.where(n_hi == j + 1, hi, 0.5 * (lo + hi))).ravel()
    lo, hi, index = lo.ravel(), hi.ravel(), np.tile(j, n_s)
    s2 = np.repeat(omega * omega, c)
    live = np.flatnonzero(sense == 0)
    for _ in range(200):
        if not len(live):
            break
        lol, hil, jl = lo[live], hi[live], index[live]
        xl = np.where(hil > 4 * lol, np.sqrt(lol * hil), 0.5 * (lol + hil))
        count = _secular(W2, g2, ab2, xl, s2[live], False)[1]
        above = count > jl
        lo[live], hi[live] = np.where(above, lol, xl), np.where(above, xl, hil)
        side = np.where(count == jl, 1, np.where(count == jl + 1, -1, 0))
        x[live], sense[live] = xl, side
        live = live[(side == 0) & (hil - lol > 4 * np.finfo(float).eps * xl)]
    return x, sense


def _laguerre(W2, g2, ab2, x, sense, s2, reference):
    """Laguerre's iteration from ``x`` up (``sense`` 1) or down (-1) to the nearest root
    of the polynomial ``p`` (:func:`_secular`), all entries at once; ``x`` is updated.
    Where ``sense`` is 0 the first step takes it from ``f(x)``: up where its sign is
    ``reference`` (that of the cell's lower end, :func:`_tabled_starts`), else down.

    An entry stops after a step below ``1e-14`` of ``x``, or one (below ``1e-6``) whose
    cubic convergence leaves an error below ``1e-16`` of ``x``: with ``s`` the step and
    ``s_0`` the one before, the error left is ``s (s / s_0)^3``; or where ``p`` is zero or
    has changed sign (the root, or past it by round-off: Laguerre's iterates do not pass
    it), or a step no longer shrinks at round-off.
    """
    c = len(W2)
    index = np.flatnonzero((sense != 0) | ~np.isnan(reference))
    xl, s2l = x[index], s2[index]
    f, side, G, H = _secular(W2, g2, ab2, xl, s2l)
    sl = np.where(sense[index] != 0, sense[index], np.where(np.sign(f) == reference[index], 1, -1))
    start, before = side, np.full(len(xl), np.nan)
    for _ in range(100):
        with np.errstate(divide="ignore", invalid="ignore"):
            root = np.sqrt(np.maximum((c - 1) * (c * H - G * G), 0.0))
            step = c / (G - sl * root)
            size = np.abs(step)
            # p = 0 or of the other sign: at the root, or past it by round-off
            go = (np.isfinite(step) & (side == start)
                  & ~((size >= before) & (size <= 1e-8 * xl)))
            xl = np.where(go, xl - step, xl)
            ratio = size / before
            cubic = (size <= 1e-6 * xl) & (size * ratio * ratio * ratio <= 1e-16 * xl)
        keep = go & (size > 1e-14 * xl) & ~cubic
        if not keep.all():
            x[index[~keep]] = xl[~keep]
            index, xl, s2l, sl, size, start = (index[keep], xl[keep], s2l[keep], sl[keep],
                                               size[keep], start[keep])
            if not len(index):
                break
        before = size
        _, side, G, H = _secular(W2, g2, ab2, xl, s2l)
    x[index] = xl
    return x


def _rank_two_frequencies(W, a, b, omega):
    """The natural frequencies (rad/s, ascending) of ``W^2 - x^2 + i x Omega (a b^T -
    b a^T)`` for every ``Omega`` (all nonzero): counted, and found by Laguerre's method.

    With ``D = W^2 - x^2``, ``A = [a b]``, ``J = [[0, 1], [-1, 0]]`` and the 2 x 2 ``P =
    A^T D^-1 A``, Haynsworth's inertia additivity on the bordered matrix ``[[D, A], [A^T,
    i J / (x Omega)]]`` counts the natural frequencies below ``x``: the negative
    eigenvalues of the Hermitian ``Q(x) = D + i x Omega A J A^T`` (:func:`harmonic_speeds`'
    minmax principle), ``#{W_k < x} + neg(-P - i J / (x Omega)) - 1``. The 2 x 2 has the
    determinant ``-f / (x Omega)^2``, ``f = 1 - (x Omega)^2 sum_{k<l} g_kl^2 / (d_k d_l)``
    (Cauchy-Binet, no cancellation; ``g = a b^T - b a^T``), and the trace ``-(p_aa +
    p_bb)``. The squared frequencies are the roots of the polynomial ``p(x^2) = det(D) f``
    of degree ``n``, all real: from a point with ``j`` (or ``j + 1``) frequencies below
    it, Laguerre's iteration climbs (descends) monotonically and cubically to the
    ``j``-th (0-based). The starting points come from a table of ``f``'s speed-free part
    (:func:`_tabled_starts`: one root per cell, so the sign of ``f`` tells the side); a
    speed the table does not resolve (two roots in one cell) starts from the count at the
    bounds and between the frequencies at rest, and bisection. Every mode of every speed
    at once.
    """
    g = np.outer(a, b) - np.outer(b, a)
    g2, ab2, W2 = g * g, a * a + b * b, W * W
    c, n_s = len(W), len(omega)
    bottom, top = _bounds(W2, g, omega)
    x, sense = np.zeros(n_s * c), np.zeros(n_s * c, dtype=int)
    speed, guess, below = _tabled_starts(W2, g2, omega, bottom, top)
    found = np.bincount(speed, minlength=n_s)
    ok = found[speed] == c
    entry = speed[ok] * c + np.tile(np.arange(c), int(ok.sum()) // c)
    x[entry], reference = guess[ok], np.zeros(n_s * c)
    reference[entry] = below[ok]
    bad = np.flatnonzero(found != c)
    if len(bad):
        xb, sb = _bracketed_starts(W2, g2, ab2, W, omega[bad], bottom[bad], top[bad])
        rows = (bad[:, None] * c + np.arange(c)).ravel()
        x[rows], sense[rows] = xb, sb
        reference[rows[sb == 0]] = np.nan                     # no start: left as it is
    _laguerre(W2, g2, ab2, x, sense, np.repeat(omega * omega, c), reference)
    return np.sqrt(x).reshape(n_s, c)


def _rank_two_vectors(W, a, b, omega, x):
    """Mode vectors ``eta`` (unit energy) of ``(W^2 - x^2 + i x Omega (a b^T - b a^T))
    eta = 0`` at the frequencies ``x`` (n_s, c) of :func:`_rank_two_frequencies`, and the
    largest residual of each speed relative to ``max(W^2, x^2) |eta|``.

    ``eta = D^-1 A v`` with ``v`` the null vector of the 2 x 2 ``I + i tau J P`` (``tau =
    x Omega``, :func:`_rank_two_frequencies`) against the larger of its rows: ``v = (-i
    tau p_bb, 1 + i tau p_ab)`` gives ``A v = b + i tau (p_ab b - p_bb a)``, ``v = (1 - i
    tau p_ab, i tau p_aa)`` gives ``a + i tau (p_aa b - p_ab a)``; real arithmetic, the
    modes at rest down axis 0.
    """
    n_s, c = x.shape
    W2, x2 = W * W, (x * x).ravel()
    tau = (x * omega[:, None]).ravel()
    with np.errstate(divide="ignore", invalid="ignore"):
        d = W2[:, None] - x2[None, :]                                      # (c, n_s c)
        q = 1.0 / d
        p_aa, p_bb, p_ab = (a * a) @ q, (b * b) @ q, (a * b) @ q
        first = p_bb * p_bb >= p_aa * p_aa
        real = np.where(first, b[:, None], a[:, None])
        imag = tau * np.where(first, p_ab * b[:, None] - p_bb * a[:, None],
                              p_aa * b[:, None] - p_ab * a[:, None])
        er, ei = q * real, q * imag
        energy = np.sum((W2[:, None] + x2) * (er * er + ei * ei), axis=0)
        scale = 1.0 / np.sqrt(energy)
        er *= scale
        ei *= scale
        g = np.outer(a, b) - np.outer(b, a)
        # (D + i tau g)(er + i ei)
        rr = d * er - tau * (g @ ei)
        ri = d * ei + tau * (g @ er)
        size = np.sqrt(rr * rr + ri * ri).max(axis=0) / (
            np.maximum(W2[-1], x2) * np.sqrt(er * er + ei * ei).max(axis=0))
    residual = size.reshape(n_s, c).max(axis=1)
    eta = (er + 1j * ei).reshape(c, n_s, c).transpose(1, 0, 2)
    return eta, np.where(np.isfinite(residual), residual, np.inf)


def proportional_modes(M, K, G1, omega, vectors: bool = False):
    """Undamped natural frequencies of ``M q'' + Omega G_1 q' + K q = 0`` over speed.

    The gyroscopic term of a sweep in which every rotor turns at the same speed (or the
    swept one alone) is proportional to it. When ``G_1`` is of rank two in the modes at
    rest (:data:`RANK_TWO_RTOL`: one rotor, on bearings or rigid, or any number of rigid
    rotors in the payload, whose momenta add up to one ``h``, ``[h x]`` of rank two),
    ``Phi^T G_1 Phi = a b^T - b a^T`` and the determinant of ``W^2 - omega^2 + i omega
    Omega (a b^T - b a^T)`` is ``det(W^2 - omega^2)`` times a scalar function: the
    frequencies are counted and found as roots, every mode of every speed at once
    (:func:`_rank_two_frequencies`), and the mode vectors are in closed form
    (:func:`_rank_two_vectors`). A speed where two frequencies nearly coincide
    (:data:`CLUSTER_RTOL`) or a vector leaves a residual above round-off takes the
    Hermitian eigensolver of ``i S`` (:func:`gyroscopic_modes`), as does every speed
    when ``G_1`` is of higher rank (rotors on bearings at different places) or the sweep
    has fewer than :data:`CLOSED_FORM_BATCH` turning speeds.

    Parameters
    ----------
    M, K : ndarray, shape (n, n)
        Symmetric positive definite mass and stiffness.
    G1 : ndarray, shape (n, n)
        Skew-symmetric gyroscopic matrix per unit speed (rad/s).
    omega : array_like, shape (n_s,)
        Speeds (rad/s).
    vectors : bool
        Also return the mode vectors ``q`` (complex; the motion is ``Re(q e^{i omega t})``).

    Returns
    -------
    frequencies : ndarray, shape (n_s, n)
        Hz, ascending at each speed.
    shapes : ndarray, shape (n_s, n, n), complex
        Only with ``vectors``: as :func:`gyroscopic_modes`'.
    """
    W, Phi = _rest_modes(M, K)
    return _proportional_modes(W, Phi, Phi.T @ G1 @ Phi, omega, vectors)


def _proportional_modes(W, Phi, g1, omega, vectors: bool):
    """:func:`proportional_modes` in the modes at rest (``g1 = Phi^T G_1 Phi``); the
    shapes are ``Phi eta`` (any ``Phi`` with the rows wanted)."""
    return _with_decoupled(*_proportional_solution(W, g1, omega, vectors), W, Phi, vectors)


def _proportional_solution(W, g1, omega, vectors: bool):
    """``(omega_live, eta_live, live, rest)`` of :func:`proportional_modes` in the modes
    at rest (:func:`_modal_solution`)."""
    omega = np.atleast_1d(np.asarray(omega, float))
    turning = omega != 0
    live, rest = _coupled(np.abs(g1).max(axis=0) * float(turning.any()))
    factors = _rank_two(g1[live][:, live]) if turning.sum() >= CLOSED_FORM_BATCH else None
    if factors is None:
        return _modal_solution(W, omega[:, None, None] * g1[None], vectors)
    a, b = factors
    Wl = W[live]
    omega_live = np.tile(Wl, (len(omega), 1))
    omega_live[turning] = _rank_two_frequencies(Wl, a, b, omega[turning])
    if not vectors:
        return omega_live, None, live, rest
    c = len(live)
    eta_live = np.zeros((len(omega), c, c), dtype=complex)
    eta_live[:, np.arange(c), np.arange(c)] = 1.0 / (np.sqrt(2.0) * Wl)
    again = turning & _clustered(omega_live)
    spun = turning & ~again
    if spun.any():
        eta_live[spun], residual = _rank_two_vectors(Wl, a, b, omega[spun], omega_live[spun])
        again[np.flatnonzero(spun)[~(residual <= 1e3 * np.finfo(float).eps * c)]] = True
    if again.any():
        g = omega[again, None, None] * g1[live][:, live][None]
        omega_live[again], Z = _hermitian_modes(_skew_system(Wl, g), True)
        eta_live[again] = Z[:, :c] / Wl[None, :, None]
    return omega_live, eta_live, live, rest


def _unit_speed(model, rotor=None):
    """The gyroscopic matrix per rad/s of the swept rotors in the working coordinates, or
    None when a rotor that is not swept turns (the term is then not proportional)."""
    G = gyroscopic_matrix(model, [0.0, 30.0 / np.pi], rotor)              # Omega = 0, 1 rad/s
    if np.any(G[0] != 0):
        return None
    d = np.ones(model.n) if model._working is model else model._d
    return d[:, None] * G[1] * d[None, :]


def spinning_modes(model, speeds_rpm=None, vectors: bool = False, rotor=None):
    """Undamped gyroscopic natural frequencies (and modes) of a model over speed.

    When the gyroscopic term is proportional to the speed (every rotor swept, or the
    swept one alone turning: :func:`proportional_modes`, closed form for a term of rank
    two); otherwise :func:`gyroscopic_modes`.

    Parameters
    ----------
    model : LinearModel
    speeds_rpm : array_like, optional
        Common speed of every rotor (rpm) per case; default: the model's own speeds.
    vectors : bool
        Also return the mode vectors in the model's coordinates.
    rotor : str, optional
        Only this rotor takes ``speeds_rpm`` (:func:`gyroscopic_matrix`).

    Returns
    -------
    frequencies : ndarray, shape (n_s, n)
        Hz, ascending at each speed.
    shapes : ndarray, shape (n_s, n, n), complex
        Only with ``vectors``.
    """
    w = model._working
    d = np.ones(model.n) if w is model else model._d
    if speeds_rpm is None:                       # the model's own speeds: Omega = 1 rad/s
        G1, omega = d[:, None] * gyroscopic_matrix(model)[0] * d[None, :], np.ones(1)
    else:
        G1 = _unit_speed(model, rotor)
        omega = np.atleast_1d(np.asarray(speeds_rpm, float)) * np.pi / 30.0
    if G1 is not None:
        W, Phi = _rest_modes(w.M, w.K)
        if vectors and np.any(d != 1):       # the shapes in the model's coordinates
            return _proportional_modes(W, d[:, None] * Phi, Phi.T @ G1 @ Phi, omega, True)
        return _proportional_modes(W, Phi, Phi.T @ G1 @ Phi, omega, vectors)
    G = gyroscopic_matrix(model, speeds_rpm, rotor)
    result = gyroscopic_modes(w.M, w.K, d[None, :, None] * G * d[None, None, :], vectors)
    if not vectors:
        return result
    return result[0], d[None, :, None] * result[1]


#: Roots of one harmonic closer than this (relative) are one crossing of a repeated mode
#: (:func:`harmonic_speeds`).
REPEATED_RTOL = 1e-9


def harmonic_speeds(model, harmonics, rotor=None):
    """The speeds at which each harmonic line meets a natural frequency, in closed form.

    When the gyroscopic term is proportional to the swept speed (every rotor swept, or
    ``rotor`` swept and the others at rest), ``G = Omega G_1``, the line
    ``omega = h |Omega|`` meets a mode where ``(W^2 - h^2 Omega^2 + i h Omega^2 g_1) eta
    = 0`` (modes at rest, ``Omega > 0``): ``1 / Omega^2`` is an eigenvalue of the Hermitian
    ``W^-1 (h^2 - i h g_1) W^-1``, one small eigenproblem per harmonic and no root
    finding. At ``-Omega`` the matrix is the complex conjugate, with the same eigenvalues:
    the crossings are symmetric in the speed.

    Which mode the line meets follows from the inertia of ``Q(omega) = W^2 - omega^2 +
    i omega Omega g_1`` at the crossing: ``y^H Q(omega) y`` falls through zero once for
    every ``y`` (a gyroscopic system's Rayleigh functional is defined everywhere), so
    ``omega`` is the ``k``-th natural frequency exactly when zero is the ``k``-th smallest
    eigenvalue of ``Q(omega)`` (the minmax principle of Hermitian nonlinear
    eigenproblems, Voss and Werner): ``k`` is the rank of its eigenvalue nearest zero.
    Roots closer than :data:`REPEATED_RTOL` are one crossing of a repeated mode: each
    takes the next of the eigenvalues nearest zero, at the first one's speed.

    Parameters
    ----------
    model : LinearModel
    harmonics : sequence of float
        Orders ``h`` of the lines ``f = h |speed| / 60``.
    rotor : str, optional
        The rotor swept (the others keep the model's speeds); default every rotor.

    Returns
    -------
    list of (ndarray, ndarray), or None
        Per harmonic the positive speeds (rpm, ascending) at which its line meets a
        natural frequency and the 0-based index of that frequency (ascending at that
        speed, the same at minus the speed); None when a rotor that is not swept turns
        (the gyroscopic term is then not proportional to the swept speed) or the
        stiffness leaves a free motion.
    """
    G1 = _unit_speed(model, rotor)
    if G1 is None:
        return None
    w = model._working
    import scipy.linalg

    w2, Phi = scipy.linalg.eigh(w.K, w.M)
    if not np.all(w2 > 0):  # a free motion: no closed form (gyroscopic_modes refuses it)
        return None
    W = np.sqrt(w2)
    ig = 1j * (Phi.T @ G1 @ Phi)
    n, h = model.n, np.asarray(harmonics, float)[:, None, None]
    nu, xi = np.linalg.eigh((h * h * np.eye(n) - h * ig) / np.outer(W, W))   # every h at once
    # Omega^2 as the Rayleigh quotient of the unscaled pencil (W^2, h^2 - i h g_1) at
    # eta = W^-1 xi: exact to the square of the vector's error, where 1 / nu loses the
    # ratio of the largest to this nu
    eta = xi / W[:, None]
    quotient = (h[:, 0] ** 2 * np.sum(np.abs(eta) ** 2, axis=1)
                - h[:, 0] * np.real(np.sum(eta.conj() * (ig @ eta), axis=1)))
    roots = [np.sort(1.0 / np.sqrt(np.where(q > 0, q, v)[v > 0])) for q, v in zip(quotient, nu)]
    # Q(h Omega) at every root: W^2 - (h Omega)^2 + i h Omega^2 g_1
    order = np.concatenate([np.full(len(r), k) for k, r in enumerate(roots)]).astype(int)
    omega_all, h_all = np.concatenate(roots), h[order, 0, 0]
    Q = (np.diag(w2)[None] - ((h_all * omega_all) ** 2)[:, None, None] * np.eye(n)
         + (h_all * omega_all ** 2)[:, None, None] * ig[None])
    nearest_all = np.argsort(np.abs(np.linalg.eigvalsh(Q)), axis=1, kind="stable")
    found = []
    for k, omega in enumerate(roots):
        nearest = nearest_all[order == k]
        modes = nearest[:, 0].copy()
        values = omega.tolist()
        start = 0
        while start < len(values):
            stop = start + 1
            while stop < len(values) and values[stop] - values[start] <= REPEATED_RTOL * values[
                    start]:
                stop += 1
            if stop > start + 1:
                modes[start:stop] = np.sort(nearest[start, :stop - start])
                omega[start:stop] = omega[start]
            start = stop
        found.append((omega * 30.0 / np.pi, modes))
    return found


#: Share of a mode's (kinetic) norm that must whirl for it to be labelled forward/backward.
WHIRL_THRESHOLD = 1e-2

#: The labels of a whirl ratio below, within and above +- :data:`WHIRL_THRESHOLD`.
WHIRL = np.array(["backward", "none", "forward"])


def whirl_axis(model):
    """Space-frame unit vector of the rotors' total angular momentum per unit speed.

    Parameters
    ----------
    model : LinearModel

    Returns
    -------
    ndarray, shape (3,), or None
        None without rotors (or when their momenta cancel).
    """
    rotors = model.manipulator.rotors
    if not rotors:
        return None
    R0 = model.manipulator.payload.rotation
    h = sum(r.polar_inertia * (R0 @ r.axis) for r in rotors)
    norm = float(np.linalg.norm(h))
    return h / norm if norm > 1e-12 * sum(r.polar_inertia for r in rotors) else None


def whirl_form(model):
    """The Hermitian matrix ``F`` whose form ``q^H F q`` is a mode's whirl about the spin.

    For ``v(t) = Re(v e^{i omega t})`` the sense in which ``v`` turns about the unit axis
    ``a`` during a period is ``-Im(a . (conj(v) x v)) / 2 = v^H (-i [a x] / 2) v``; ``F``
    sums it over the transverse motions (the payload's translation and rotation, a
    rotor's CM and rocking), weighted by the payload's mass and transverse inertia (and
    the rotors').

    Parameters
    ----------
    model : LinearModel

    Returns
    -------
    ndarray, shape (n, n), complex, or None
        None without rotors (:func:`whirl_axis`).
    """
    a = whirl_axis(model)
    if a is None:
        return None
    man = model.manipulator
    S = model._selection()
    inertia = man.payload.inertia_space
    parts = [(S[:3], man.payload.mass),
             (S[3:], 0.5 * (np.trace(inertia) - a @ inertia @ a))]
    for rotor in man.rotors:
        if rotor.on_bearings:
            index = [model.coordinates.index(c) for c in rotor_coordinates(rotor.name)]
            E = man.payload.rotation @ rotor.transverse_axes().T
            P = np.zeros((3, model.n))
            P[:, index[:3]] = np.eye(3)
            parts.append((P, rotor.mass))
            P = np.zeros((3, model.n))
            P[:, index[3:]] = E
            parts.append((P, rotor.transverse_inertia))
    turn = -0.5j * skew(a)
    return sum(weight * P.T @ turn @ P for P, weight in parts)


def whirl_labels(model, shapes: np.ndarray, speeds_rpm) -> np.ndarray:
    """``forward``, ``backward`` or ``none`` for each mode at each speed.

    The sense of a mode is the sense in which its transverse motions turn about the spin
    axis during a period (:func:`whirl_form`), against the mode's kinetic norm
    ``q^H M q``. Forward: the same sense as the spin; below :data:`WHIRL_THRESHOLD`
    (axial modes, torsion about the axis, no speed): ``none``.

    Parameters
    ----------
    model : LinearModel
    shapes : ndarray, shape (n_s, n, n), complex
        Mode vectors (:func:`gyroscopic_modes`).
    speeds_rpm : array_like, shape (n_s,)

    Returns
    -------
    ndarray of str, shape (n_s, n)
    """
    speeds = np.atleast_1d(np.asarray(speeds_rpm, float))
    F = whirl_form(model)
    if F is None:
        return np.full(shapes.shape[::2], "none")
    # Re(q^H F q) = [qr; qi]^T [[Fr, -Fi], [Fi, Fr]] [qr; qi] in real arithmetic, every
    # mode of every speed a column
    n = shapes.shape[1]
    stacked = np.concatenate([shapes.real, shapes.imag], axis=1)           # (n_s, 2n, n)
    columns = stacked.transpose(1, 0, 2).reshape(2 * n, -1)
    form = np.block([[F.real, -F.imag], [F.imag, F.real]])
    mass = np.kron(np.eye(2), model.M)
    score = np.sum(columns * (form @ columns), axis=0).reshape(len(shapes), n)
    norm = np.sum(columns * (mass @ columns), axis=0).reshape(len(shapes), n)
    return _whirl(np.sign(speeds)[:, None] * score / norm)


def _whirl(ratio: np.ndarray) -> np.ndarray:
    """The label of each whirl ratio (signed with the speed, :func:`whirl_labels`)."""
    return WHIRL[(ratio > WHIRL_THRESHOLD).astype(int) - (ratio < -WHIRL_THRESHOLD) + 1]


def campbell_modes(model, speeds_rpm):
    """Natural frequencies and whirl of a model with every rotor at each speed of a sweep.

    What :func:`spinning_modes` (with vectors) and :func:`whirl_labels` give together,
    with the whirl taken from the mode vectors in the modes at rest (``q = Phi eta``):
    the forms ``Phi^T F Phi`` (:func:`whirl_form`) and ``Phi^T M Phi`` once, and no mode
    vectors in the model's coordinates.

    Parameters
    ----------
    model : LinearModel
    speeds_rpm : array_like, shape (n_s,)
        Speed of every rotor (rpm).

    Returns
    -------
    frequencies : ndarray, shape (n_s, n)
        Hz, ascending at each speed.
    whirl : ndarray of str, shape (n_s, n)
        ``forward``, ``backward`` or ``none`` (:func:`whirl_labels`).
    """
    speeds = np.atleast_1d(np.asarray(speeds_rpm, float))
    w = model._working
    d = np.ones(model.n) if w is model else model._d
    W, Phi = _rest_modes(w.M, w.K)
    G1 = _unit_speed(model)                  # every rotor swept: proportional to the speed
    omega_live, eta_live, live, rest = _proportional_solution(
        W, Phi.T @ G1 @ Phi, speeds * np.pi / 30.0, True)
    b, c = len(speeds), len(live)
    omega = np.concatenate([omega_live, np.broadcast_to(W[rest], (b, len(rest)))], axis=1)
    order = np.argsort(omega, axis=1, kind="stable")
    frequencies = np.take_along_axis(omega, order, axis=1) / (2 * np.pi)
    F = whirl_form(model)
    if F is None:
        return frequencies, np.full(omega.shape, "none")
    P = d[:, None] * Phi                                     # q = P eta
    form, mass = P.T @ F @ P, P.T @ model.M @ P
    coupled = np.zeros((b, 0))
    if c:
        E = eta_live.transpose(1, 0, 2).reshape(c, b * c)   # every mode a column
        score = np.real(np.sum(E.conj() * (form[np.ix_(live, live)] @ E), axis=0))
        norm = np.real(np.sum(E.conj() * (mass[np.ix_(live, live)] @ E), axis=0))
        coupled = (score / norm).reshape(b, c)
    ratio = np.concatenate([coupled, np.broadcast_to(
        np.real(np.diag(form))[rest] / np.diag(mass)[rest], (b, len(rest)))], axis=1)
    ratio = np.take_along_axis(ratio, order, axis=1)
    return frequencies, _whirl(np.sign(speeds)[:, None] * ratio)


__all__ = ["CLOSED_FORM_BATCH", "CLUSTER_RTOL", "DECOUPLED_RTOL", "RANK_TWO_RTOL",
           "REPEATED_RTOL", "SMALL_BATCH", "WHIRL_THRESHOLD", "campbell_modes",
           "gyroscopic_modes", "harmonic_speeds", "proportional_modes", "skew_frequencies",
           "skew_modes", "spinning_modes", "whirl_axis", "whirl_form", "whirl_labels"]
