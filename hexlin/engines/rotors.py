"""Spinning rotors in a linear model: gyroscopic coupling and rotors on bearings.

Linearised about rest with each rotor at constant speed ``Omega`` relative to the payload,
a rotor of polar inertia ``J_p`` about the space-frame axis ``a = R0 axis`` keeps its
angular momentum ``h = J_p Omega a`` attached to whatever carries it. With the payload's
small rotation ``theta`` (space frame, so that its angular velocity is ``theta'`` at rest),
the rate of change of ``h`` is ``theta' x h``; Euler's equation of the payload gains

    I theta'' - [h x] theta' + ... = T,

a skew-symmetric (gyroscopic) term ``Omega G`` with ``G = -J_p [a x]`` in the
velocity-proportional matrix. It does no work, so the undamped model's eigenvalues stay on
the imaginary axis, and reversing the speed transposes it: ``T(Omega) = T(-Omega)^T`` for
work-conjugate signals.

A rotor on its bearings is one more rigid body with five coordinates appended to the
model's (``<name>.x, .y, .z``: its CM's translation, space frame; ``<name>.rocking_1, _2``:
its small rotations about the two transverse axes ``e1, e2``, :meth:`Rotor.transverse_axes`
in the space frame); its rotation about the spin axis is the payload's (the speed loop).

A rotor with ``free_spin`` has no speed loop: nothing torques it about its axis, so its
spin momentum stays ``J_p Omega`` and its rotation about the axis is a cyclic coordinate
that nothing else depends on (left out). The gyroscopic term is the same; only the
inertia changes: a rigid rotor's ``J_p a a^T`` leaves the payload's mass matrix
(:func:`hexlin.description.rotors.carried_inertia`), and a rotor on its bearings no longer
turns with its housing about the axis.
Bearing springs and dashpots act between the rotor and the housing point at ``position``:
radial (along ``e1, e2``), axial (along ``a``) and rocking (about ``e1, e2``). Its
gyroscopic term acts on its own rocking coordinates.

Everything here is numeric and works on any :class:`~hexlin.engines.model.LinearModel`:
:func:`add_rotors` once after an engine, :func:`at_speed` for another speed without
deriving anything again (``C = C_static + sum Omega_i G_i``). The modes at speed, the Campbell
diagram's frequencies and the whirl are in :mod:`hexlin.engines.spinning`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..errors import ModelError
from ..kinematics import skew

# LinearModel and PlantMaps (hexlin.engines.model, .plants) appear in annotations only:
# the model calls into this module, so it does not import the model.

#: Coordinate suffixes of a rotor on its bearings.
ROTOR_COORDINATES = ("x", "y", "z", "rocking_1", "rocking_2")


def rotor_coordinates(name: str) -> tuple:
    """Names of the five coordinates of a rotor on its bearings.

    Parameters
    ----------
    name : str
        The rotor's name.

    Returns
    -------
    tuple of str
        ``RW1.x, RW1.y, RW1.z, RW1.rocking_1, RW1.rocking_2``.
    """
    return tuple(f"{name}.{c}" for c in ROTOR_COORDINATES)


def _pad_rows(X, rows):
    return None if X is None else np.concatenate(
        [X, np.zeros((rows, *X.shape[1:]))], axis=0)


def _pad_cols(X, cols):
    return None if X is None else np.concatenate(
        [X, np.zeros((*X.shape[:-1], cols))], axis=-1)


def _extended_plant(P, extra: int):
    """The plant maps with ``extra`` coordinates that no base, actuator or sensor sees."""
    if P is None or extra == 0:
        return P
    return dataclasses.replace(
        P, Mz=_pad_rows(P.Mz, extra), Cz=_pad_rows(P.Cz, extra), Kz=_pad_rows(P.Kz, extra),
        Bf=_pad_rows(P.Bf, extra), elong_q=_pad_cols(P.elong_q, extra),
        piece_q=_pad_cols(P.piece_q, extra), payload=_pad_cols(P.payload, extra),
        joint_z=None if P.joint_z is None else tuple(_pad_rows(X, extra) for X in P.joint_z))


def add_rotors(model):
    """The linear model with its manipulator's rotors added, at their ``speed_rpm``.

    Parameters
    ----------
    model : LinearModel
        From an engine, without rotor terms (the rotors are read from
        ``model.manipulator.rotors``).

    Returns
    -------
    LinearModel
        The same class; ``gyroscopic`` holds each rotor's ``G`` (per rad/s),
        ``static_damping`` the damping without them, ``C`` both at the rotors' speeds.
        Without rotors: ``model`` itself.
    """
    manipulator = model.manipulator
    rotors = manipulator.rotors
    if not rotors:
        return model
    if model.gyroscopic:
        raise ModelError("model: its rotors are already in it (use at_speed for another "
                         "speed)")
    R0 = manipulator.payload.rotation
    n = model.n
    bearing = [r for r in rotors if r.on_bearings]
    n2 = n + 5 * len(bearing)
    S = np.hstack([model._selection(), np.zeros((6, n2 - n))])
    St, Sr = S[:3], S[3:]
    M, C, K = (np.zeros((n2, n2)) for _ in range(3))
    M[:n, :n], C[:n, :n], K[:n, :n] = model.M, model.C, model.K
    gyroscopic, coordinates, bodies = [], list(model.coordinates), []
    spin = np.array([[0.0, 1.0], [-1.0, 0.0]])  # -[a x] on (e1, e2), e1 x e2 = a
    j = n
    for rotor in rotors:
        a = R0 @ rotor.axis
        G = np.zeros((n2, n2))
        if not rotor.on_bearings:
            G[:] = Sr.T @ (-rotor.polar_inertia * skew(a)) @ Sr
            gyroscopic.append(G)
            if rotor.free_spin:  # the payload no longer drags J_p about the axis
                M -= rotor.polar_inertia * Sr.T @ np.outer(a, a) @ Sr
            continue
        E = R0 @ rotor.transverse_axes().T          # (3, 2) space-frame e1, e2
        p = R0 @ rotor.position
        u, phi = slice(j, j + 3), slice(j + 3, j + 5)
        T = np.zeros((6, n2))                        # rotor CM translation and rotation
        T[:3, u] = np.eye(3)
        T[3:, phi] = E
        if not rotor.free_spin:                      # the spin-axis rotation is the payload's
            T[3:] += np.outer(a, a) @ Sr
        inertia = (rotor.transverse_inertia * (np.eye(3) - np.outer(a, a))
                   + rotor.polar_inertia * np.outer(a, a))
        M += T.T @ _block(rotor.mass * np.eye(3), inertia) @ T
        # bearing deformation: rotor CM against the housing point p (u_p + theta_p x p)
        relative = T[:3] - St + skew(p) @ Sr
        rocking = -E.T @ Sr
        rocking[:, phi] += np.eye(2)
        D = np.vstack([E.T @ relative, (a @ relative)[None], rocking])
        kr, ka, kt = rotor.bearing
        cr, ca, ct = rotor.bearing_damping
        K += D.T @ np.diag([kr, kr, ka, kt, kt]) @ D
        C += D.T @ np.diag([cr, cr, ca, ct, ct]) @ D
        G[phi, phi] = rotor.polar_inertia * spin
        gyroscopic.append(G)
        coordinates += rotor_coordinates(rotor.name)
        bodies.append((rotor.name, R0 @ rotor.position, T, _block(rotor.mass * np.eye(3),
                                                                   inertia)))
        j += 5
    extra = n2 - n
    static = C.copy()
    C = static + sum(r.speed_rad_s * G for r, G in zip(rotors, gyroscopic))
    source = model.plant_source
    if extra:
        def plant_source(model=model, extra=extra):
            return _extended_plant(model.plant, extra)
    else:
        plant_source = source
    changes = dict(
        coordinates=tuple(coordinates), M=M, C=C, K=K, B=_pad_rows(model.B, extra),
        Wq=_pad_cols(model.Wq, extra), Wv=_pad_cols(model.Wv, extra),
        Wa=_pad_cols(model.Wa, extra), link_Wq=_pad_cols(model.link_Wq, extra),
        link_Wv=_pad_cols(model.link_Wv, extra), link_Wa=_pad_cols(model.link_Wa, extra),
        plant_source=plant_source, gyroscopic=tuple(gyroscopic), static_damping=static)
    if extra and hasattr(model, "body_map"):  # the constrained engine's bodies
        changes.update(
            bodies=model.bodies + tuple(b[0] for b in bodies),
            body_positions=np.vstack([model.body_positions] + [b[1] for b in bodies]),
            body_map=np.vstack([_pad_cols(model.body_map, extra)] + [b[2] for b in bodies]),
            body_mass=_block(model.body_mass, *[b[3] for b in bodies]))
    return dataclasses.replace(model, **changes)


def _block(*blocks):
    import scipy.linalg
    return scipy.linalg.block_diag(*blocks)


def at_speed(model, speed_rpm):
    """The model with its rotors at other speeds, nothing derived again.

    Parameters
    ----------
    model : LinearModel
        A model with rotors (from :func:`hexlin.linearize` of a model with ``[[rotors]]``).
    speed_rpm : float or mapping
        One speed for every rotor (rpm) or ``{rotor name: rpm}`` (the others keep theirs).

    Returns
    -------
    LinearModel
        ``C = static_damping + sum_i Omega_i G_i``; every other matrix is shared.
    """
    manipulator = model.manipulator.at_speed(speed_rpm)
    C = model.static_damping + sum(r.speed_rad_s * G for r, G in
                                   zip(manipulator.rotors, model.gyroscopic))

    def plant_source(model=model):
        return model.plant
    return dataclasses.replace(model, manipulator=manipulator, C=C, plant_source=plant_source)


def gyroscopic_matrix(model, speeds_rpm=None, rotor=None) -> np.ndarray:
    """``sum_i Omega_i G_i`` of a model's rotors (the speed-dependent part of ``C``).

    Parameters
    ----------
    model : LinearModel
    speeds_rpm : array_like, shape (n_s,), optional
        Speed (rpm) for each of ``n_s`` cases: of every rotor, or of ``rotor`` alone;
        default: the model's own speeds (one case).
    rotor : str, optional
        The rotor whose speed ``speeds_rpm`` sets (the others keep the model's speeds).

    Returns
    -------
    ndarray, shape (n_s, n, n)
    """
    n = model.n
    own = sum((r.speed_rad_s * G for r, G in zip(model.manipulator.rotors,
                                                 model.gyroscopic)), np.zeros((n, n)))
    if speeds_rpm is None:
        return own[None]
    omega = np.atleast_1d(np.asarray(speeds_rpm, float)) * np.pi / 30.0
    if not model.gyroscopic:
        return np.zeros((len(omega), n, n))
    if rotor is None:
        return omega[:, None, None] * sum(model.gyroscopic)[None]
    names = [r.name for r in model.manipulator.rotors]
    if rotor not in names:
        raise ModelError(f"rotor: no rotor named {rotor!r}; rotors: {', '.join(names)}")
    k = names.index(rotor)
    G = model.gyroscopic[k]
    rest = own - model.manipulator.rotors[k].speed_rad_s * G
    return rest[None] + omega[:, None, None] * G[None]


__all__ = ["ROTOR_COORDINATES", "add_rotors", "at_speed", "gyroscopic_matrix", "rotor_coordinates"]
