"""The compliant engine's assembly stages
(:func:`hexlin.engines.constrained.linearize_compliant`): the bodies and their mass
matrix, every joint component as a spring or a constraint, the elimination of the
constraints link by link, the springs in the reduced coordinates and the base joints'
reactions."""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from ..conventions import MOTIONS
from ..description.joints import COMPONENTS, JointStiffness
from ..description.model import Manipulator
from ..errors import ModelError
from ..kinematics import joint_frame, skew


def _select_rows(Y: np.ndarray, order, tol: float = 1e-8):
    """Greedy choice of independent rows of Y in the given priority order.

    Rows are dimensionless deformations per unit (orthonormal) strut motion, O(1) when
    the deformation really depends on the motion; rows below ``tol`` are round-off.
    """
    chosen, basis = [], np.zeros((0, Y.shape[1]))
    for i in order:
        row = Y[i]
        norm = np.linalg.norm(row)
        if norm < tol or len(chosen) == Y.shape[1]:
            continue
        resid = row - basis.T @ (basis @ row) if len(basis) else row
        if np.linalg.norm(resid) > tol * norm:
            chosen.append(i)
            basis = np.vstack([basis, resid / np.linalg.norm(resid)])
    return chosen, basis


def _bodies(manipulator: Manipulator):
    """Bodies (payload, then the top and bottom piece of each link): names, CM positions
    at rest (space frame) and the mass matrix over their motions (translation of each CM,
    small rotation), shape (6 n_bodies, 6 n_bodies)."""
    links, payload = manipulator.links, manipulator.payload
    N = 6 * (1 + 2 * len(links))
    names, positions = ["payload"], [np.zeros(3)]
    M = np.zeros((N, N))
    M[:3, :3] = payload.mass * np.eye(3)
    M[3:6, 3:6] = payload.inertia_space
    for i, link in enumerate(links):
        s, n, b0 = link.strut, link.direction, link.base_joint
        transverse = np.eye(3) - np.outer(n, n)
        for j, (label, m, inertia, eta) in enumerate((("top", s.m_t, s.I_t, s.eta_t),
                                                      ("bottom", s.m_b, s.I_b, s.eta_b))):
            body = 1 + 2 * i + j
            names.append(f"link{i + 1}.{label}")
            positions.append(b0 - eta * s.L * n)
            M[6 * body:6 * body + 3, 6 * body:6 * body + 3] = m * np.eye(3)
            M[6 * body + 3:6 * body + 6, 6 * body + 3:6 * body + 6] = inertia * transverse
    return names, np.array(positions), M


def _joints(manipulator: Manipulator, bases, tops, positions, row_scale):
    """Every joint component of every link: a spring (finite stiffness) or a constraint.

    Returns ``(springs, per_link)``: ``springs`` lists ``(deformation row over the body
    motions x, stiffness, damping, name, row over the base motion z)``; ``per_link`` per
    link its joint frame, the constraint rows, the candidate rows for the deformation
    coordinates (by priority), its base joint's rows and both joints.
    """
    N = 6 * len(positions)
    g = manipulator.reference_point

    def point(body, X):
        J = np.zeros((3, N))
        if body is not None:
            J[:, 6 * body:6 * body + 3] = np.eye(3)
            J[:, 6 * body + 3:6 * body + 6] = -skew(X - positions[body])
        return J

    def rotation(body):
        J = np.zeros((3, N))
        if body is not None:
            J[:, 6 * body + 3:6 * body + 6] = np.eye(3)
        return J

    def joint_rows(A, B, X, Q):
        """Deformation components of joint (A -> B at X) in frame Q, rows over x."""
        t = Q.T @ (point(B, X) - point(A, X))
        r = Q.T @ (rotation(B) - rotation(A))
        return np.vstack([t, r[[1, 2, 0]]])

    def ground_rows(X, Q):
        """Deformation of a base joint at X from the base motion z (rows over z)."""
        t = Q.T @ np.hstack([np.eye(3), -skew(X - g)])
        r = Q.T @ np.hstack([np.zeros((3, 3)), np.eye(3)])
        return -np.vstack([t, r[[1, 2, 0]]])

    springs = []  # (deformation row over x, stiffness, damping, name)
    per_link = []
    for i, link in enumerate(manipulator.links):
        s, Q = link.strut, joint_frame(link.direction)
        top, bottom = 1 + 2 * i, 2 + 2 * i
        prismatic = JointStiffness(axial=s.k, shear=None, bending=None, torsion=None,
                                   axial_damping=s.c)
        no_ground = np.zeros((6, 6))
        joints = (("top", tops[i], joint_rows(0, top, link.pin, Q), no_ground),
                  ("spring", prismatic, joint_rows(bottom, top, link.base_joint, Q), no_ground),
                  ("base", bases[i], joint_rows(None, bottom, link.base_joint, Q),
                   ground_rows(link.base_joint, Q)))
        constraints, candidates, base_rows = [], [], None
        for label, joint, D, Dz in joints:
            for c, comp in enumerate(COMPONENTS):
                kv, cv = joint.stiffness[c], joint.damping[c]
                scaled = D[c] * row_scale[c]
                if math.isinf(kv):
                    constraints.append((label, c, scaled, Dz[c] * row_scale[c]))
                else:
                    springs.append((D[c], kv, cv, f"link{i + 1}.{label}_{comp}", Dz[c]))
                    cname = "compression" if label == "spring" else comp
                    # priority: stiffness, with rotations compared as k / L^2
                    weight = kv / row_scale[c] ** 2 + 1e-300 * cv
                    candidates.append((weight, f"link{i + 1}.{label}_{cname}", scaled,
                                       c, Dz[c] * row_scale[c]))
            if label == "base":
                base_rows, base_z = D, Dz
        per_link.append(dict(Q=Q, constraints=constraints, candidates=candidates,
                             base_rows=base_rows, base_z=base_z, base=bases[i], top=tops[i]))
    return springs, per_link


def _eliminate(manipulator: Manipulator, per_link, col, row_scale):
    """Eliminate the constraints, link by link: the coordinates (free payload motions,
    then per link its chosen joint deformations and any mechanism directions), the body
    motions from them ``x = T q`` and from the base motion ``Tz`` (coordinates held), and
    the coordinate index of each chosen deformation by name."""
    N = len(col)
    free = [MOTIONS.index(m) for m in manipulator.free_motions]
    pay_cols = np.arange(6)
    coordinates = list(manipulator.free_motions)
    blocks = []  # (link index, T_link rows over strut columns, columns for payload / extra)
    n_extra_total = 0
    exact_rows = {}  # name of a chosen deformation -> index of its coordinate
    for i, info in enumerate(per_link):
        scols = np.arange(6 + 12 * i, 18 + 12 * i)
        A = np.array([r for _, _, r, _ in info["constraints"]]) * col
        A_z = np.array([r for _, _, _, r in info["constraints"]])
        A_s, A_p = A[:, scols], A[:, pay_cols]
        rank = np.linalg.matrix_rank(A_s, tol=1e-10 * max(np.abs(A_s).max(), 1.0))
        if rank < len(A):
            rigid = sorted({f"{lab} {COMPONENTS[c]}" for lab, c, _, _ in info["constraints"]
                            if lab != "spring"})
            raise ModelError(
                f"links[{i}]: the rigid joint components ({', '.join(rigid)}) "
                "over-constrain the strut or form a rigid path from the payload to the "
                "base, so its reactions are not determined; give one of them a finite "
                "stiffness (for example torsion at the top or the base)")
        null = scipy.linalg.null_space(A_s, rcond=1e-10)
        r = null.shape[1]
        cand = info["candidates"]
        Y = np.array([c[2] * col for c in cand]).reshape(len(cand), N) if cand else \
            np.zeros((0, N))
        Ys = Y[:, scols] @ null if r else np.zeros((len(cand), 0))
        order = sorted(range(len(cand)), key=lambda j: -cand[j][0])
        chosen, _ = _select_rows(Ys, order) if r else ([], None)
        n_mech = r - len(chosen)
        rows = [A_s]
        if chosen:
            rows.append(Y[chosen][:, scols])
        mech = None
        if n_mech:
            sel = Ys[chosen] if chosen else np.zeros((0, r))
            mech_local = scipy.linalg.null_space(sel) if chosen else np.eye(r)
            mech = null @ mech_local
            rows.append(mech.T)
        square = np.vstack(rows)
        inv = np.linalg.inv(square)
        # x_s_hat = inv @ [ -A_p x_p_hat ; z_hat - Y_p x_p_hat ; eta ]
        rhs_p = np.vstack([-A_p, -(Y[chosen][:, pay_cols] if chosen else np.zeros((0, 6))),
                           np.zeros((n_mech, 6))])
        T_p = inv @ rhs_p
        Y_z = np.array([c[4] for c in cand]).reshape(len(cand), 6)
        T_z = inv @ np.vstack([-A_z, -Y_z[chosen], np.zeros((n_mech, 6))])
        T_e = inv[:, len(A):]
        for pos, j in enumerate(chosen):
            exact_rows[cand[j][1]] = len(free) + n_extra_total + pos
        names_extra = [cand[j][1] for j in chosen] + [f"link{i + 1}.mech{m + 1}"
                                                       for m in range(n_mech)]
        scale_extra = [row_scale[cand[j][3]] for j in chosen] + [1.0] * n_mech
        blocks.append((scols, T_p, T_e, np.array(scale_extra), n_extra_total, T_z))
        coordinates += names_extra
        n_extra_total += len(names_extra)

    n = len(free) + n_extra_total
    T = np.zeros((N, n))
    Tz = np.zeros((N, 6))  # body motions from the base motion (coordinates held)
    pay_scale = col[:6]
    for k, m in enumerate(free):
        T[m, k] = 1.0
    for scols, T_p, T_e, sc, offset, T_z in blocks:
        Tz[scols] = col[scols][:, None] * T_z
        # physical: x_s = col_s * x_s_hat; x_p_hat = x_p / col_p; z_hat = sc * z
        Ts = col[scols][:, None] * (T_p / pay_scale)[:, free]
        T[scols, :len(free)] = Ts
        if T_e.shape[1]:
            T[scols, len(free) + offset:len(free) + offset + T_e.shape[1]] = (
                col[scols][:, None] * T_e * sc)
    return coordinates, T, Tz, exact_rows


def _spring_matrices(springs, T, Tz, exact_rows, lref: float) -> dict:
    """The springs and dashpots in the reduced coordinates.

    A chosen coordinate IS its spring's deformation: its row of ``D T`` is set to the
    exact unit vector, so that a huge stiffness never multiplies round-off (which would
    leak k * eps into the payload block). Returns the body-force maps ``KT, CT`` (over
    q) and ``KTz, CTz`` (over z), the reduced ``Kr, Cr, Kz, Cz``, each spring's
    deformation rows by name (``deformation``, ``deformation_z``) and the dimensionless
    rows of the springs or dashpots (``rows_k``) and of the dashpots (``rows_c``).
    """
    N, n_all = T.shape
    KT, CT = np.zeros((N, n_all)), np.zeros((N, n_all))
    Kr, Cr = np.zeros((n_all, n_all)), np.zeros((n_all, n_all))
    deformation, deformation_z = {}, {}
    KTz, CTz = np.zeros((N, 6)), np.zeros((N, 6))
    Kz, Cz = np.zeros((n_all, 6)), np.zeros((n_all, 6))
    rows_k, rows_c = [], []  # dimensionless deformation rows of springs / dashpots
    for D, kv, cv, sname, Dz in springs:
        sname = sname.replace("spring_axial", "spring_compression")
        DT = D @ T
        DTz = D @ Tz + Dz
        if sname in exact_rows:
            DT = np.zeros(n_all)
            DT[exact_rows[sname]] = 1.0
            DTz = np.zeros(6)  # the coordinate is the deformation, whatever the base does
        deformation[sname] = DT
        deformation_z[sname] = DTz
        KTz += kv * np.outer(D, DTz)
        CTz += cv * np.outer(D, DTz)
        Kz += kv * np.outer(DT, DTz)
        Cz += cv * np.outer(DT, DTz)
        dim = DT * (lref if ("bending" in sname or "torsion" in sname) else 1.0)
        if kv > 0 or cv > 0:
            rows_k.append(dim)
        if cv > 0:
            rows_c.append(dim)
        KT += kv * np.outer(D, DT)
        CT += cv * np.outer(D, DT)
        Kr += kv * np.outer(DT, DT)
        Cr += cv * np.outer(DT, DT)
    return dict(KT=KT, CT=CT, Kr=Kr, Cr=Cr, KTz=KTz, CTz=CTz, Kz=Kz, Cz=Cz,
                deformation=deformation, deformation_z=deformation_z, rows_k=rows_k,
                rows_c=rows_c)


def _base_reactions(manipulator: Manipulator, per_link, col, row_scale, T, Tz, sp, loads):
    """Per link, the base joint's reaction on the ground (force, couple, moment of the
    force about G, space frame) from the constraint multipliers and the base springs.

    ``loads`` are the body forces from ``q, q', q'', z, z', z''`` and the actuators
    (``KT, CT, MT, KTz, CTz, MTz, F_act``). Returns ``(link_W, link_Z, link_F)``: the
    rows over ``q, q', q''`` (three arrays (n_links, 9, n)), over ``z, z', z''`` and over
    the actuators (n_links, 9, n_links).
    """
    links, g = manipulator.links, manipulator.reference_point
    nl, n = len(links), T.shape[1]
    deformation, deformation_z = sp["deformation"], sp["deformation_z"]
    link_W = [np.zeros((nl, 9, n)) for _ in range(3)]
    link_Z = [np.zeros((nl, 9, 6)) for _ in range(3)]
    link_F = np.zeros((nl, 9, nl))
    KT, CT, MT, KTz, CTz, MTz, F_act = loads
    for i, info in enumerate(per_link):
        scols = np.arange(6 + 12 * i, 18 + 12 * i)
        cons = info["constraints"]
        A_hat_s = np.array([r for _, _, r, _ in cons])[:, scols] * col[scols]
        left = np.linalg.pinv(A_hat_s.T)
        row_sc = np.array([row_scale[c] for _, c, _, _ in cons])
        # multipliers from q, q', q'', z, z', z'' and the actuators: A^T lambda equals
        # the pieces' inertia and spring forces minus the actuator forces
        lam = [row_sc[:, None] * (left @ (col[scols][:, None] * X[scols]))
               for X in (KT, CT, MT, KTz, CTz, MTz, -F_act)]
        # base reaction on the ground in the joint frame (q, v, a, z, zv, za, f maps)
        react = [np.zeros((6, X.shape[1])) for X in (KT, CT, MT, KTz, CTz, MTz, F_act)]
        base = info["base"]
        cidx = {(lab, c): j for j, (lab, c, _, _) in enumerate(cons)}
        for c in range(6):
            if ("base", c) in cidx:
                j = cidx[("base", c)]
                for w in range(7):
                    react[w][c] = -lam[w][j]
            else:
                name = f"link{i + 1}.base_{COMPONENTS[c]}"
                Dt = deformation.get(name)
                Dtz = deformation_z.get(name)
                if Dt is None:
                    Dt = info["base_rows"][c] @ T
                    Dtz = info["base_rows"][c] @ Tz + info["base_z"][c]
                react[0][c] = base.stiffness[c] * Dt
                react[1][c] = base.damping[c] * Dt
                react[3][c] = base.stiffness[c] * Dtz
                react[4][c] = base.damping[c] * Dtz
        Q = info["Q"]
        arm = skew(links[i].base_joint - g)
        for w, target in enumerate([link_W[0][i], link_W[1][i], link_W[2][i], link_Z[0][i],
                                    link_Z[1][i], link_Z[2][i], link_F[i]]):
            force = Q @ react[w][0:3]
            couple = Q @ react[w][[5, 3, 4]]
            target[:] = np.vstack([force, couple, arm @ force])
    return link_W, link_Z, link_F
