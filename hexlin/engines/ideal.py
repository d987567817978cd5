"""The ideal-joint engine: M, C, K and output maps summed from the link contributions.

Coordinates ``q`` are the payload's small motions about rest in the space frame,
``[x, y, z, rx, ry, rz]`` (translation of the CM in m, small rotation in rad), minus
any locked ones; the equations are those of :mod:`hexlin.engines.model`.

Each link's contribution comes from the cached symbolic derivation in
:mod:`hexlin.symbolic.links`, evaluated for all links of one boundary condition at once.
"""

from __future__ import annotations

import functools

import numpy as np
import scipy.linalg

from ..conventions import MOTIONS
from ..description.model import Manipulator
from ..errors import ModelError
from ..symbolic import codegen
from ..kinematics import skew
from .model import LinearModel
from .plants import PlantMaps
from ..results.modes import _describe
from .linalg import check_finite


def link_parameters(manipulator: Manipulator) -> dict:
    """Numeric parameters of the links, grouped by boundary condition.

    Parameters
    ----------
    manipulator : Manipulator
        Supplies the links and the reference point G.

    Returns
    -------
    dict
        ``{bc: (indices, [array per symbolic PARAMETER])}``.
    """
    links = manipulator.links
    groups: dict = {}
    g = manipulator.reference_point
    for i, link in enumerate(links):
        s = link.strut
        row = [*link.direction, *link.pin, *g, s.L, s.k, s.c, s.eta_t, s.m_t, s.I_t,
               s.eta_b, s.m_b, s.I_b]
        groups.setdefault(link.bc, ([], []))
        groups[link.bc][0].append(i)
        groups[link.bc][1].append(row)
    return {bc: (np.array(idx), list(np.array(rows).T)) for bc, (idx, rows) in groups.items()}


def _check_constrained(K: np.ndarray, coordinates, length: float) -> None:
    """Raise a ModelError naming a payload motion that no strut resists."""
    scale = np.array([1.0 if c in ("x", "y", "z") else length for c in coordinates])
    k_hat = K / np.outer(scale, scale)
    values, vectors = np.linalg.eigh(k_hat)
    free = int(np.sum(values <= 1e-9 * max(values.max(), 0.0)))
    if free:
        motion = _describe(vectors[:, 0] / scale, coordinates)
        count = "" if free == 1 else f" ({free} independent motions are free, this among them)"
        raise ModelError(
            f"links: the geometry leaves the payload's {motion} unconstrained{count} (no "
            "strut resists it); add or reorient links, or lock it (locked = [...] with "
            f"{', '.join(MOTIONS)})")


def linearize_ideal(manipulator: Manipulator, joint_moments: bool = True) -> LinearModel:
    """Assemble the linear model of a manipulator with ideal joints from its links.

    Parameters
    ----------
    manipulator : Manipulator
    joint_moments : bool
        Include the base joints' reaction couples in the total base moment (default:
        the physical total). ``False`` reproduces the paper's printed mu_r,G, which
        sums only the moments of the axial forces about G.

    Returns
    -------
    LinearModel
        Its plant maps (:func:`plant_maps`) are built when first needed.

    Raises
    ------
    ModelError
        If a free payload motion is resisted by no strut.

    """
    nl = len(manipulator.links)
    mass, damping, stiffness = (np.zeros((nl, 6, 6)) for _ in range(3))
    link_W = [np.zeros((nl, 9, 6)) for _ in range(3)]
    for bc, (idx, params) in link_parameters(manipulator).items():
        m, c, k, wq, wv, wa = codegen.numeric(bc).linear(*params)
        for target, value in zip((mass, damping, stiffness, *link_W), (m, c, k, wq, wv, wa)):
            target[idx] = np.moveaxis(value, -1, 0)
    payload = manipulator.payload
    M = scipy.linalg.block_diag(payload.mass * np.eye(3), payload.inertia_space) + mass.sum(0)
    C, K = damping.sum(0), stiffness.sum(0)
    R0 = payload.rotation
    B = scipy.linalg.block_diag(R0, R0)
    totals = []
    for W in link_W:
        force = W[:, 0:3].sum(0)
        moment = W[:, 6:9].sum(0) + (W[:, 3:6].sum(0) if joint_moments else 0.0)
        totals.append(np.vstack([force, moment]))
    free = [MOTIONS.index(m) for m in manipulator.free_motions]
    if not free:
        raise ModelError("locked: all six payload motions are locked, so ideal links have "
                         "nothing left to move (compliant joints can still be analysed)")
    Kf = K[np.ix_(free, free)]
    for value, name, what in ((M, "M", "mass matrix"), (C, "C", "damping matrix"),
                              (K, "K", "stiffness matrix")):
        check_finite(value, name, what)
    _check_constrained(Kf, manipulator.free_motions, manipulator.length_scale)

    def sub(A):
        return A[np.ix_(free, free)]
    return LinearModel(
        plant_source=functools.partial(plant_maps, manipulator, free),
        manipulator=manipulator, coordinates=manipulator.free_motions,
        M=sub(M), C=sub(C), K=Kf, B=B[free], Wq=totals[0][:, free], Wv=totals[1][:, free],
        Wa=totals[2][:, free], link_Wq=link_W[0][:, :, free], link_Wv=link_W[1][:, :, free],
        link_Wa=link_W[2][:, :, free], joint_moments=joint_moments)


def plant_maps(manipulator: Manipulator, free) -> PlantMaps:
    """Base-motion, actuator and sensor maps from the moving-base link derivation.

    Per link, :func:`hexlin.symbolic.links.derive_plant` gives the rest Jacobians in
    ``xi = [u, ub, th]``; with ``u = [E, -[d x]] q`` (pin), ``ub = [E, -[(B0 - G) x]] z``
    (the base joint's base-fixed point) and ``th`` the base rotation, the link's kinetic,
    spring and dissipation energies in ``(q, z)`` give the couplings ``Mz, Cz, Kz``; the
    generalised forces conjugate to ``ub`` and ``th`` give the force and couple on the
    base, and the actuator's virtual work ``-f grad . delta xi`` its input map.

    Parameters
    ----------
    manipulator : Manipulator
    free : sequence of int
        Indices of the free payload motions in ``x, y, z, rx, ry, rz``.

    Returns
    -------
    PlantMaps
    """
    links = manipulator.links
    nl = len(links)
    g = manipulator.reference_point
    # rest Jacobians over xi = [u, ub, th], links first: (nl, 3, 9) and the gradient (nl, 9)
    J_top, J_bottom, J_omega = (np.empty((nl, 3, 9)) for _ in range(3))
    grad = np.empty((nl, 9))
    for bc, (idx, params) in link_parameters(manipulator).items():
        parts = codegen.numeric_plant(bc)(*params)
        for target, part in zip((J_top, J_bottom, J_omega, grad), parts):
            target[idx] = np.moveaxis(part, -1, 0).reshape(len(idx), *target.shape[1:])

    def strut(name):
        return np.array([getattr(link.strut, name) for link in links])[:, None, None]
    directions = np.array([link.direction for link in links])
    pins = np.array([link.pin for link in links])
    arm = np.moveaxis(skew((np.array([link.base_joint for link in links]) - g).T), -1, 0)
    eye = np.eye(3)
    Gamma = np.zeros((nl, 9, 12))
    Gamma[:, 0:3, 0:3], Gamma[:, 0:3, 3:6] = eye, -np.moveaxis(skew(pins.T), -1, 0)
    Gamma[:, 3:6, 6:9], Gamma[:, 3:6, 9:12] = eye, -arm
    Gamma[:, 6:9, 9:12] = eye
    Gq, Gz = Gamma[:, :, :6], Gamma[:, :, 6:]
    GqT = np.swapaxes(Gq, 1, 2)

    def gram(J):
        return np.swapaxes(J, 1, 2) @ J
    mass = (strut("m_t") * gram(J_top) + strut("m_b") * gram(J_bottom)
            + (strut("I_t") + strut("I_b")) * gram(J_omega))
    spring = grad[:, :, None] * grad[:, None, :]
    couplings, link_z, joint_z, joint_direct = [], [], [None] * 3, []
    for k, X in enumerate((strut("k") * spring, strut("c") * spring, mass)):
        XG = X @ Gz
        couplings.append((GqT @ XG).sum(0))
        force, couple = -XG[:, 3:6], -XG[:, 6:9]
        link_z.append(np.concatenate([force, couple, arm @ force], axis=1))
        Xv = X[:, :, 3:9]  # the joint's own motion v = [ub, th] is xi[3:9]
        joint_z[2 - k] = np.moveaxis(GqT @ Xv, 0, 1)[free]
        joint_direct.append(-Xv[:, 3:9])
    Kz, Cz, Mz = couplings
    link_f = np.concatenate([-grad[:, 3:6], -grad[:, 6:9],
                             -(arm @ grad[:, 3:6, None])[:, :, 0]], axis=1)
    elong = -(grad[:, None, :] @ Gamma)[:, 0]
    piece = -((directions[:, None, :] @ J_top) @ Gamma)[:, 0]
    return PlantMaps(Mz=Mz[free], Cz=Cz[free], Kz=Kz[free], Bf=elong[:, :6].T[free],
                     link_z=tuple(link_z), link_f=link_f, elong_q=elong[:, free],
                     elong_z=elong[:, 6:], piece_q=piece[:, free], piece_z=piece[:, 6:],
                     directions=directions, joint_z=tuple(joint_z),
                     joint_direct=tuple(joint_direct))
