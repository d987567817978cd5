"""The modes of a spinning model: gyroscopic eigenproblems, Campbell data and whirl.

At speed the undamped model ``M q'' + Omega G q' + K q = 0`` (``G`` skew-symmetric,
:func:`hexlin.engines.rotors.gyroscopic_matrix`) has purely imaginary eigenvalues. In the
modes at rest it becomes a real skew-symmetric matrix ``S`` per speed, whose eigenvalues
``i sigma`` are the gyroscopic natural frequencies: :func:`skew_frequencies` and
:func:`skew_modes` solve it for a whole batch of speeds at once (a real problem of half the
size), :func:`gyroscopic_modes` and :func:`spinning_modes` build it from a model,
:func:`harmonic_speeds` finds where a harmonic line ``h * speed`` meets a mode, and
:func:`whirl_labels` tells forward from backward whirl.
"""

from __future__ import annotations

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
    rocking pairs at rest), from the Hermitian eigensolver of ``i S``.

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
    import scipy.linalg

    n = M.shape[0]
    message = ("K: the gyroscopic modes need a positive definite mass and stiffness (a "
               "free rigid-body motion has no natural frequency)")
    try:
        np.linalg.cholesky(K)
        w2, Phi = scipy.linalg.eigh(K, M)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
        raise ModelError(message) from None
    if not np.all(w2 > 0):
        raise ModelError(message)
    W = np.sqrt(w2)
    g = Phi.T @ G @ Phi                                                    # (n_s, n, n)
    size = np.abs(g).max(axis=(0, 1)) if len(g) else np.zeros(n)
    live = (np.flatnonzero(size > DECOUPLED_RTOL * size.max()) if size.max() > 0
            else np.zeros(0, dtype=int))
    rest = np.setdiff1d(np.arange(n), live)
    c, b = len(live), len(G)
    gl = g[:, live][:, :, live]
    S = np.zeros((b, 2 * c, 2 * c))
    S[:, :c, c:] = np.diag(W[live])
    S[:, c:, :c] = -np.diag(W[live])
    S[:, c:, c:] = -gl
    small = b < SMALL_BATCH
    if not c:
        omega_live = np.zeros((b, 0))
    elif small:
        # a few speeds: one Hermitian eigensolve of i S each costs less than the batched
        # reduction's fixed cost; its eigenvalue mu is lambda = -i mu of S, and the c
        # negative ones are +i omega (ascending omega = descending mu)
        if vectors:
            mu, Z = np.linalg.eigh(1j * S)
            Z = Z[:, :, c - 1::-1]
        else:
            mu = np.linalg.eigvalsh(1j * S)
        omega_live = -mu[:, c - 1::-1]
    elif vectors:
        omega_live, Z, residual = skew_modes(S)
        # a cluster (or two frequencies out of order by round-off), or a poor vector
        again = (np.any(np.diff(omega_live, axis=1) <= CLUSTER_RTOL * omega_live[:, 1:], axis=1)
                 | ~(residual <= 1e3 * np.finfo(float).eps * c))
        if again.any():
            mu, vectors_again = np.linalg.eigh(1j * S[again])
            Z[again] = vectors_again[:, :, c - 1::-1]
            omega_live[again] = -mu[:, c - 1::-1]
    else:
        omega_live = skew_frequencies(S)
    omega = np.concatenate([omega_live, np.broadcast_to(W[rest], (b, len(rest)))], axis=1)
    if not vectors:
        return np.sort(omega, axis=1) / (2 * np.pi)
    eta = np.zeros((b, n, n), dtype=complex)
    if c:
        # z = [W eta, eta'] of unit norm: unit energy
        eta[:, live[:, None], np.arange(c)] = Z[:, :c] / W[live][None, :, None]
    eta[:, rest, c + np.arange(len(rest))] = 1.0 / (np.sqrt(2.0) * W[rest])
    order = np.argsort(omega, axis=1, kind="stable")
    omega = np.take_along_axis(omega, order, axis=1)
    shapes = np.take_along_axis(Phi @ eta, order[:, None, :], axis=2)
    return omega / (2 * np.pi), shapes


def spinning_modes(model, speeds_rpm=None, vectors: bool = False, rotor=None):
    """Undamped gyroscopic natural frequencies (and modes) of a model over speed.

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
    G = gyroscopic_matrix(model, speeds_rpm, rotor)
    w = model._working
    d = np.ones(model.n) if w is model else model._d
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
    G = gyroscopic_matrix(model, [0.0, 30.0 / np.pi], rotor)              # Omega = 0, 1 rad/s
    if np.any(G[0] != 0):
        return None
    w = model._working
    d = np.ones(model.n) if w is model else model._d
    import scipy.linalg

    w2, Phi = scipy.linalg.eigh(w.K, w.M)
    if not np.all(w2 > 0):  # a free motion: no closed form (gyroscopic_modes refuses it)
        return None
    W = np.sqrt(w2)
    ig = 1j * (Phi.T @ (d[:, None] * G[1] * d[None, :]) @ Phi)
    found = []
    for h in harmonics:
        nu, xi = np.linalg.eigh((h * h * np.eye(model.n) - h * ig) / np.outer(W, W))
        # Omega^2 as the Rayleigh quotient of the unscaled pencil (W^2, h^2 - i h g_1) at
        # eta = W^-1 xi: exact to the square of the vector's error, where 1 / nu loses
        # the ratio of the largest to this nu
        eta = xi[:, nu > 0] / W[:, None]
        quotient = (h * h * np.sum(np.abs(eta) ** 2, axis=0)
                    - h * np.real(np.sum(eta.conj() * (ig @ eta), axis=0)))
        omega = np.sort(1.0 / np.sqrt(np.where(quotient > 0, quotient, nu[nu > 0])))
        # Q(h Omega) at each root: W^2 - (h Omega)^2 + i h Omega^2 g_1
        Q = (np.diag(w2)[None] - ((h * omega) ** 2)[:, None, None] * np.eye(model.n)
             + (h * omega ** 2)[:, None, None] * ig[None])
        lam = np.linalg.eigvalsh(Q)
        nearest = np.argsort(np.abs(lam), axis=1, kind="stable")
        modes = np.empty(len(omega), dtype=int)
        start = 0
        while start < len(omega):
            stop = start + 1
            while stop < len(omega) and omega[stop] - omega[start] <= REPEATED_RTOL * omega[
                    start]:
                stop += 1
            modes[start:stop] = np.sort(nearest[start, :stop - start])
            omega[start:stop] = omega[start]
            start = stop
        found.append((omega * 30.0 / np.pi, modes))
    return found


#: Share of a mode's (kinetic) norm that must whirl for it to be labelled forward/backward.
WHIRL_THRESHOLD = 1e-2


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
    conj = shapes.conj()
    score = np.real(np.sum(conj * (F @ shapes), axis=1))
    norm = np.real(np.sum(conj * (model.M @ shapes), axis=1))
    ratio = np.sign(speeds)[:, None] * score / norm
    return np.where(ratio > WHIRL_THRESHOLD, "forward",
                    np.where(ratio < -WHIRL_THRESHOLD, "backward", "none"))


__all__ = ["CLUSTER_RTOL", "DECOUPLED_RTOL", "REPEATED_RTOL", "SMALL_BATCH", "WHIRL_THRESHOLD",
           "gyroscopic_modes", "harmonic_speeds", "skew_frequencies", "skew_modes",
           "spinning_modes", "whirl_axis", "whirl_form", "whirl_labels"]
