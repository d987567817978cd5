"""The ideal-joint engine: M, C, K and output maps summed from the link contributions.

Coordinates ``q`` are the payload's small motions about rest in the space frame,
``[x, y, z, rx, ry, rz]`` (translation of the CM in m, small rotation in rad), minus
any locked ones; the equations are those of :mod:`hexlin.engines.model`.

Each link's contribution comes from the cached symbolic derivation in
:mod:`hexlin.symbolic.links`, evaluated for all links of one boundary condition at once.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..conventions import BOUNDARY_CONDITIONS, MOTIONS
from ..description.model import STRUT_FIELDS, Manipulator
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


def _scaled_stiffness(K, coordinates, length):
    """``K`` with rotations scaled by ``length`` (N, n, n), and the scales (N, n)."""
    rot = np.array([c not in ("x", "y", "z") for c in coordinates])
    scale = np.where(rot[None, :], np.asarray(length, dtype=float)[:, None], 1.0)
    return K / (scale[:, :, None] * scale[:, None, :]), scale


def unconstrained(K, coordinates, length):
    """True where a payload motion is resisted by no strut, for a batch of stiffnesses.

    A motion is free when an eigenvalue of the stiffness with rotations scaled by
    ``length`` is below 1e-9 of the largest (:func:`linearize_ideal` names it).

    Parameters
    ----------
    K : ndarray, shape (N, n, n)
    coordinates : tuple of str
    length : ndarray, shape (N,)
        Rotation scale (m).

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    values = np.linalg.eigvalsh(_scaled_stiffness(K, coordinates, length)[0])
    return np.sum(values <= 1e-9 * np.maximum(values.max(axis=1), 0.0)[:, None], axis=1) > 0


#: Smallest lower bound on ``lambda_min / lambda_max`` of the scaled stiffness that
#: :func:`constrained_by_modes` accepts: twice the 1e-9 of :func:`unconstrained`, a
#: margin far above the round-off of either eigen-solve.
_CONSTRAINED_BOUND = 2e-9


def constrained_by_modes(w2, chol, coordinates, length):
    """True where the modes alone prove :func:`unconstrained` False (no second eigen-solve).

    With ``S`` the rotation scale of :func:`unconstrained`, ``K^ = S^-1 K S^-1`` and
    ``M^ = S^-1 M S^-1`` have the generalised eigenvalues ``w2`` of (K, M), so by the
    Rayleigh quotient ``lambda_min(K^) / lambda_max(K^) >= (w2_min / w2_max) / cond(M^)``,
    and ``cond(M^) <= trace(M^)^n / det(M^)`` (from the Cholesky factor ``L`` of M:
    ``trace(M^) = |S^-1 L|_F^2``, ``det(M^) = prod(L_ii / s_i)^2``). Where this lower
    bound is above :data:`_CONSTRAINED_BOUND` every motion is resisted; elsewhere (a
    near-mechanism, an extreme mass ratio) :func:`unconstrained` decides.

    Parameters
    ----------
    w2 : ndarray, shape (N, n)
        Ascending generalised eigenvalues of (K, M).
    chol : ndarray, shape (N, n, n)
        Lower Cholesky factors of M.
    coordinates : tuple of str
    length : ndarray, shape (N,)
        Rotation scale, as for :func:`unconstrained`.

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    rot = np.array([c not in ("x", "y", "z") for c in coordinates])
    scale = np.where(rot[None, :], length[:, None], 1.0)
    L = chol / scale[:, :, None]
    n = len(coordinates)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        log_cond = (n * np.log(np.einsum("nij,nij->n", L, L))
                    - 2 * np.log(np.abs(np.einsum("nii->ni", L))).sum(axis=1))
        log_ratio = np.log(w2[:, 0]) - np.log(w2[:, -1])
        return (w2[:, 0] > 0) & (log_ratio - log_cond > math.log(_CONSTRAINED_BOUND))


def _check_constrained(K: np.ndarray, coordinates, length: float) -> None:
    """Raise a ModelError naming a payload motion that no strut resists."""
    k_hat, scale = _scaled_stiffness(K[None], coordinates, np.array([length]))
    values, vectors = np.linalg.eigh(k_hat[0])
    free = int(np.sum(values <= 1e-9 * max(values.max(), 0.0)))
    if free:
        motion = _describe(vectors[:, 0] / scale[0], coordinates)
        count = "" if free == 1 else f" ({free} independent motions are free, this among them)"
        raise ModelError(
            f"links: the geometry leaves the payload's {motion} unconstrained{count} (no "
            "strut resists it); add or reorient links, or lock it (locked = [...] with "
            f"{', '.join(MOTIONS)})")


def link_arrays(manipulator: Manipulator) -> dict:
    """The arguments of :func:`assemble` for one manipulator (a batch of one).

    Parameters
    ----------
    manipulator : Manipulator

    Returns
    -------
    dict
        ``directions, pins`` (1, nl, 3), ``reference`` (1, 3), ``strut`` (field ->
        (1, nl)), ``bcs`` (1, nl), ``mass`` (1,), ``inertia`` (1, 3, 3), ``rotation``.
    """
    links, payload = manipulator.links, manipulator.payload
    return dict(directions=np.array([[link.direction for link in links]]),
                pins=np.array([[link.pin for link in links]]),
                reference=np.asarray(manipulator.reference_point, dtype=float)[None],
                strut={f: np.array([[getattr(link.strut, f) for link in links]])
                       for f in STRUT_FIELDS},
                bcs=np.array([[link.bc for link in links]], dtype=object),
                mass=np.array([payload.mass]), inertia=payload.inertia[None],
                rotation=payload.rotation)


def _pin_level(directions, strut, bcs):
    """The generated pin-level link matrices, (9, 3, 3, nl, N): ``M0, C0, K0``, the base
    force maps of ``u, v, a`` and the joint couple maps of ``u, v, a``."""
    N, nl = bcs.shape
    R = N * nl
    pin_level = np.zeros((81, R))
    # Link-major rows (R = link * N + design): summing over links adds contiguous rows.
    flat_bc = np.ascontiguousarray(bcs.T).reshape(R)
    columns = [directions[..., 0], directions[..., 1], directions[..., 2]] + [
        strut[f] for f in codegen.PIN_PARAMETERS[3:]]
    columns = [np.ascontiguousarray(np.asarray(c, dtype=float).T).reshape(R) for c in columns]
    for bc in BOUNDARY_CONDITIONS:
        rows = flat_bc == bc
        if rows.all():
            pin_level[:] = codegen.numeric_pin(bc)(*columns)
        elif rows.any():
            pin_level[:, rows] = codegen.numeric_pin(bc)(*[c[rows] for c in columns])
    return pin_level.reshape(9, 3, 3, nl, N)


# 3x3 matrices as nested lists of (nl, N) arrays (None = exact zero): every product is a
# few whole-array operations, links summed along the contiguous leading axis.

def _mm(A, B):
    out = []
    for i in range(3):
        row = []
        for k in range(3):
            terms = [A[i][j] * B[j][k] for j in range(3)
                     if A[i][j] is not None and B[j][k] is not None]
            row.append(sum(terms[1:], terms[0]) if terms else None)
        out.append(row)
    return out


def _skew(v):
    x, y, z = (np.ascontiguousarray(v[..., i].T) for i in range(3))
    return [[None, -z, y], [z, None, -x], [-y, x, None]]


def _block(out, rows, cols, A, sign=1.0):
    """Sum of ``sign A`` over links into ``out[:, rows:rows+3, cols:cols+3]``."""
    for i in range(3):
        for k in range(3):
            out[:, rows + i, cols + k] = 0.0 if A[i][k] is None else sign * A[i][k].sum(axis=0)


def _link_block(out, rows, cols, A, sign=1.0):
    """``sign A`` per link into ``out[:, :, rows:rows+3, cols:cols+3]`` (N, nl, ., .)."""
    for i in range(3):
        for k in range(3):
            out[:, :, rows + i, cols + k] = 0.0 if A[i][k] is None else sign * A[i][k].T


def _times_jacobian(out, rows, X, S, block=_block):
    """``X J`` with ``J = [E, -S]`` into ``out`` (rows ``rows``, columns 0-5)."""
    block(out, rows, 0, X)
    block(out, rows, 3, _mm(X, S), -1.0)


def assemble(directions, pins, reference, strut, bcs, mass, inertia, rotation, free,
             joint_moments: bool = True, per_link: bool = False) -> dict:
    """M, C, K, B and the output maps of N ideal-joint manipulators at once.

    The engine of :func:`linearize_ideal` (N = 1) and of the design studies: per link
    the pin-level matrices that :func:`hexlin.symbolic.codegen.numeric_pin` generated
    from the SymPy derivation (:func:`hexlin.symbolic.links.derive`: ``M0, C0, K0`` and
    the base maps), taken to payload coordinates with the pin Jacobian ``J = [E, -[d x]]``
    (``J^T X J``; base force ``F J``, joint couple ``Cp J``, moment ``[(B0 - G) x] F J``)
    and summed over links, all as whole-array operations over designs and links.

    Parameters
    ----------
    directions, pins : ndarray, shape (N, nl, 3)
        Unit strut directions (pin towards base) and pins relative to the payload CM (m).
    reference : ndarray, shape (N, 3)
        Reference point G of the base moment (m).
    strut : dict
        Table 2 field (:data:`hexlin.description.model.STRUT_FIELDS`) -> (N, nl).
    bcs : ndarray of str, shape (N, nl)
        Boundary condition of each link.
    mass : ndarray, shape (N,)
        Payload mass (kg).
    inertia : ndarray, shape (N, 3, 3)
        Payload inertia about the CM, body frame (kg m^2).
    rotation : ndarray, shape (3, 3)
        The payload's rest orientation (body to space).
    free : sequence of int
        Indices of the free payload motions in ``x, y, z, rx, ry, rz`` (the coordinates
        kept, in this order).
    joint_moments : bool
        Include the base joints' reaction couples in the base moment.
    per_link : bool
        Also return each link's output maps.

    Returns
    -------
    dict
        ``M, C, K`` (N, n, n), ``B`` (N, n, 6), ``Wq, Wv, Wa`` (N, 6, n); with
        ``per_link`` ``link_Wq, link_Wv, link_Wa`` (N, nl, 9, n): rows base force, joint
        couple on the base, moment of the base force about G.
    """
    N, nl = bcs.shape
    free = list(free)
    pin_level = _pin_level(directions, strut, bcs)

    def matrix(b):
        return [[pin_level[b, i, j] for j in range(3)] for i in range(3)]

    S = _skew(pins)  # J = [E, -S], J^T = [E; S]
    arm = _skew(pins + strut["L"][:, :, None] * directions - reference[:, None, :])
    M, C, K = (np.empty((N, 6, 6)) for _ in range(3))
    for target, b in zip((M, C, K), range(3)):
        X = matrix(b)
        SX = _mm(S, X)
        _times_jacobian(target, 0, X, S)
        _times_jacobian(target, 3, SX, S)
    W, link_W = [], []
    for i in range(3):
        F, Cp = matrix(3 + i), matrix(6 + i)
        moment = _mm(arm, F)
        if per_link:
            out = np.empty((N, nl, 9, 6))
            for rows, X in ((0, F), (3, Cp), (6, moment)):
                _times_jacobian(out, rows, X, S, _link_block)
            link_W.append(out[..., free])
        if joint_moments:
            moment = [[a + c for a, c in zip(ra, rc)] for ra, rc in zip(moment, Cp)]
        out = np.empty((N, 6, 6))
        _times_jacobian(out, 0, F, S)
        _times_jacobian(out, 3, moment, S)
        W.append(out[:, :, free])
    M[:, :3, :3] += mass[:, None, None] * np.eye(3)
    M[:, 3:, 3:] += rotation @ inertia @ rotation.T
    B = np.zeros((6, 6))
    B[:3, :3], B[3:, 3:] = rotation, rotation
    ix = np.ix_(free, free)
    out = dict(M=M[:, ix[0], ix[1]], C=C[:, ix[0], ix[1]], K=K[:, ix[0], ix[1]],
               B=np.broadcast_to(B[free], (N, len(free), 6)), Wq=W[0], Wv=W[1], Wa=W[2])
    if per_link:
        out.update(link_Wq=link_W[0], link_Wv=link_W[1], link_Wa=link_W[2])
    return out


def linearize_ideal(manipulator: Manipulator, joint_moments: bool = True) -> LinearModel:
    """Assemble the linear model of a manipulator with ideal joints from its links.

    The batch of one of :func:`assemble`.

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
    free = [MOTIONS.index(m) for m in manipulator.free_motions]
    if not free:
        raise ModelError("locked: all six payload motions are locked, so ideal links have "
                         "nothing left to move (compliant joints can still be analysed)")
    arrays = {k: v[0] for k, v in assemble(**link_arrays(manipulator), free=range(6),
                                           joint_moments=joint_moments, per_link=True).items()}
    for name, what in (("M", "mass matrix"), ("C", "damping matrix"),
                       ("K", "stiffness matrix")):
        check_finite(arrays[name], name, what)
    ix = np.ix_(free, free)
    Kf = arrays["K"][ix]
    _check_constrained(Kf, manipulator.free_motions, manipulator.length_scale)
    return LinearModel(
        plant_source=functools.partial(plant_maps, manipulator, free),
        manipulator=manipulator, coordinates=manipulator.free_motions,
        M=arrays["M"][ix], C=arrays["C"][ix], K=Kf, B=arrays["B"][free],
        **{k: arrays[k][..., free] for k in ("Wq", "Wv", "Wa", "link_Wq", "link_Wv",
                                              "link_Wa")}, joint_moments=joint_moments)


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
