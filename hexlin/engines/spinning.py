"""The modes of a spinning model over speed: Campbell data, crossings and whirl.

At speed the undamped model ``M q'' + Omega G q' + K q = 0`` (``G`` skew-symmetric,
:func:`hexlin.engines.rotors.gyroscopic_matrix`) has purely imaginary eigenvalues.
:func:`spinning_modes` gives its natural frequencies (and modes) over speed, from the
closed form of a term of rank two (:func:`hexlin.engines.rank_two.proportional_modes`) or
the batched gyroscopic eigenproblem (:func:`hexlin.engines.gyroscopic.gyroscopic_modes`);
:func:`harmonic_speeds` finds where a harmonic line ``h * speed`` meets a mode,
:func:`whirl_labels` tells forward from backward whirl, and :func:`campbell_modes` takes
the whirl of a whole sweep from the modes at rest without the model's coordinates.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import skew
from .gyroscopic import _rest_modes, gyroscopic_modes
from .rank_two import _proportional_modes, _proportional_solution
from .rotors import gyroscopic_matrix, rotor_coordinates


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
    swept one alone turning: :func:`hexlin.engines.rank_two.proportional_modes`, closed
    form for a term of rank two); otherwise :func:`hexlin.engines.gyroscopic.gyroscopic_modes`.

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
        Mode vectors (:func:`hexlin.engines.gyroscopic.gyroscopic_modes`).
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


__all__ = ["REPEATED_RTOL", "WHIRL_THRESHOLD", "campbell_modes", "harmonic_speeds",
           "spinning_modes", "whirl_axis", "whirl_form", "whirl_labels"]
