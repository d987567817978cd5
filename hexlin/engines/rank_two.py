"""The closed form of a gyroscopic term of rank two over speed.

A sweep of every rotor's speed (or of one, the others at rest) has ``G = Omega G_1``; one
rotor, or any number of rigid ones in the payload (their momenta add up to one ``h``),
makes ``G_1`` of rank two, ``a b^T - b a^T`` in the modes at rest. The determinant of
``W^2 - omega^2 + i omega Omega (a b^T - b a^T)`` is then ``det(W^2 - omega^2)`` times a
scalar: :func:`proportional_modes` counts the frequencies below any ``omega`` from a 2 x 2
matrix, finds each as a root by Laguerre's method (every mode of every speed at once,
starting from a table of the speed-free part) and has the mode vectors in closed form.
Speeds it cannot take go to the eigensolvers of :mod:`hexlin.engines.gyroscopic`.
"""

from __future__ import annotations

import math

import numpy as np

from .gyroscopic import (_clustered, _coupled, _hermitian_modes,
                         _modal_solution, _rest_modes, _skew_system, _with_decoupled)


#: A gyroscopic matrix (in the modes at rest it couples) within this fraction of its
#: largest entry of a matrix of rank two takes the closed form of :func:`proportional_modes`
#: (one rotor, or any number of rigid rotors in the payload: their momenta add up to one
#: ``h``, and ``[h x]`` has rank two).
RANK_TWO_RTOL = 1e-13

#: Sweeps of fewer turning speeds than this take the eigensolvers of
#: :func:`hexlin.engines.gyroscopic.gyroscopic_modes` even with a term of rank two: the
#: closed form's fixed cost (its table, :func:`_tabled_starts`) is more than theirs on a few speeds.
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
    eigenvalues of the Hermitian ``Q(x) = D + i x Omega A J A^T``
    (:func:`hexlin.engines.spinning.harmonic_speeds`' minmax principle),
    ``#{W_k < x} + neg(-P - i J / (x Omega)) - 1``. The 2 x 2 has the determinant
    ``-f / (x Omega)^2``, ``f = 1 - (x Omega)^2 sum_{k<l} g_kl^2 / (d_k d_l)``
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
    (:data:`hexlin.engines.gyroscopic.CLUSTER_RTOL`) or a vector leaves a residual above
    round-off takes the Hermitian eigensolver of ``i S``
    (:func:`hexlin.engines.gyroscopic.gyroscopic_modes`), as does every speed when
    ``G_1`` is of higher rank (rotors on bearings at different places) or the sweep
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
        Only with ``vectors``: as :func:`hexlin.engines.gyroscopic.gyroscopic_modes`'.
    """
    W, Phi = _rest_modes(M, K)
    return _proportional_modes(W, Phi, Phi.T @ G1 @ Phi, omega, vectors)


def _proportional_modes(W, Phi, g1, omega, vectors: bool):
    """:func:`proportional_modes` in the modes at rest (``g1 = Phi^T G_1 Phi``); the
    shapes are ``Phi eta`` (any ``Phi`` with the rows wanted)."""
    return _with_decoupled(*_proportional_solution(W, g1, omega, vectors), W, Phi, vectors)


def _proportional_solution(W, g1, omega, vectors: bool):
    """``(omega_live, eta_live, live, rest)`` of :func:`proportional_modes` in the modes
    at rest (:func:`hexlin.engines.gyroscopic._modal_solution`)."""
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


__all__ = ["CLOSED_FORM_BATCH", "RANK_TWO_RTOL", "proportional_modes"]
