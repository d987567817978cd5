"""Loop kernels of the compliant-joint chains, written for numba (and plain Python).

The Newton-Euler equations of :class:`hexlin.timedomain.CompliantNonlinearModel` (see its
docstring for the model), one state at a time. Like :mod:`hexlin.symbolic._kernels`, whose
loop algebra it uses, this file is text for :func:`hexlin.symbolic.codegen.compiled`: it is
appended to that module in the generated source and compiled with it (the ``from
._kernels import`` line is dropped there: the two are one namespace). :func:`compliant_eval`
runs its stages in the order of the equations; each stage adds to the running sums
(``potential``, ``kinetic``, the payload rows) in the order the terms were always added,
so the numbers do not depend on where the stages are cut.
"""

import math

import numpy as np

from ._kernels import (angle_rates, cholesky_solve, cross, dot, lu_solve, mm, mv,
                       payload_solve, rotation_321, tmm, tmv)

#: The stages of :func:`compliant_eval`, which numba inlines into it (a call each, with a
#: dozen array arguments and a tuple back, would cost a fifth of the evaluation).
INLINE = ("_payload_terms", "_top_chain", "_top_springs", "_strut_pieces", "_pieces_kinetic",
          "_base_springs", "_constraint_rows", "_link_solve", "_condense", "_keep_link",
          "_rigid_reactions", "_rates")


# -- the chain's pieces -----------------------------------------------------------

def _rotate_local(Rf, axis, angle):
    """``Rf @ Rot(local axis, angle)`` (axis 0, 1, 2 = the frame's n, a, b)."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out = Rf.copy()
    for r in range(3):
        out[r, i] = c * Rf[r, i] + s * Rf[r, j]
        out[r, j] = -s * Rf[r, i] + c * Rf[r, j]
    return out


def _skew_times(r, J):
    """``[r x] J`` for a 3 x m matrix J."""
    out = np.empty_like(J)
    for c in range(J.shape[1]):
        out[0, c] = r[1] * J[2, c] - r[2] * J[1, c]
        out[1, c] = r[2] * J[0, c] - r[0] * J[2, c]
        out[2, c] = r[0] * J[1, c] - r[1] * J[0, c]
    return out


def _prismatic(Og, JvO, aO, Jw, w, ab, e, s, sd, k):
    """Move the chain origin by ``s e`` (e fixed in the current frame); k < 0: no rate.

    Updates ``Og`` (position), ``JvO`` (its velocity Jacobian) and ``aO`` (its
    velocity-product acceleration) in place.
    """
    st0, st1, st2 = s * e[0], s * e[1], s * e[2]
    for c in range(JvO.shape[1]):
        JvO[0, c] -= st1 * Jw[2, c] - st2 * Jw[1, c]
        JvO[1, c] -= st2 * Jw[0, c] - st0 * Jw[2, c]
        JvO[2, c] -= st0 * Jw[1, c] - st1 * Jw[0, c]
    step = np.array([st0, st1, st2])
    extra = cross(ab, step) + cross(w, cross(w, step))
    for i in range(3):
        Og[i] += step[i]
        aO[i] += extra[i]
    if k >= 0:
        we = cross(w, e)
        for i in range(3):
            JvO[i, k] += e[i]
            aO[i] += 2.0 * sd * we[i]


def _body(m, inertia_t, n, JvO, aO, Jw, w, ab, r, M, bias):
    """Add a strut piece (CM at ``O + r``, inertia ``I (E - n n^T)``) to M and bias.

    Returns the Jacobian of the CM velocity.
    """
    nm = JvO.shape[1]
    Jv = JvO.copy()
    for c in range(nm):
        Jv[0, c] -= r[1] * Jw[2, c] - r[2] * Jw[1, c]
        Jv[1, c] -= r[2] * Jw[0, c] - r[0] * Jw[2, c]
        Jv[2, c] -= r[0] * Jw[1, c] - r[1] * Jw[0, c]
    a = aO + cross(ab, r) + cross(w, cross(w, r))
    # I (E - n n^T) J_w, column by column
    IJ = np.empty((3, nm))
    for c in range(nm):
        nj = n[0] * Jw[0, c] + n[1] * Jw[1, c] + n[2] * Jw[2, c]
        for i in range(3):
            IJ[i, c] = inertia_t * (Jw[i, c] - n[i] * nj)
    for i in range(nm):
        for j in range(i, nm):
            v = m * (Jv[0, i] * Jv[0, j] + Jv[1, i] * Jv[1, j] + Jv[2, i] * Jv[2, j]) \
                + Jw[0, i] * IJ[0, j] + Jw[1, i] * IJ[1, j] + Jw[2, i] * IJ[2, j]
            M[i, j] += v
            if j != i:
                M[j, i] += v
    nw = n[0] * w[0] + n[1] * w[1] + n[2] * w[2]
    na = n[0] * ab[0] + n[1] * ab[1] + n[2] * ab[2]
    Iw = np.empty(3)
    Ia = np.empty(3)
    for i in range(3):
        Iw[i] = inertia_t * (w[i] - n[i] * nw)
        Ia[i] = inertia_t * (ab[i] - n[i] * na)
    tq = Ia + cross(w, Iw)
    for c in range(nm):
        bias[c] += m * (Jv[0, c] * a[0] + Jv[1, c] * a[1] + Jv[2, c] * a[2]) \
            + Jw[0, c] * tq[0] + Jw[1, c] * tq[1] + Jw[2, c] * tq[2]
    return Jv



# -- the stages of one evaluation ----------------------------------------------------

def _payload_terms(y, wrench, mass_p, inertia, R0, nc, h):
    """The payload's attitude ``Rp``, space angular velocity ``w0``, own mass rows ``Mpp``
    and forces ``gp`` (6) and kinetic energy; ``h`` (3, body frame) is the rigid rotors'
    angular momentum relative to the payload (a gyrostat: ``-w x (I w + h)``)."""
    alpha = y[3:6]
    dv = y[6 + nc:9 + nc]
    wb = y[9 + nc:12 + nc]
    Rrel = np.empty((3, 3))
    rotation_321(alpha, Rrel)
    Rp = mm(R0, Rrel)
    w0 = mv(Rp, wb)
    Mpp = np.zeros((6, 6))
    gp = np.zeros(6)
    for i in range(3):
        Mpp[i, i] = mass_p
        for j in range(3):
            Mpp[3 + i, 3 + j] = inertia[i, j]
    Iw = mv(inertia, wb)
    gp[0:3] = mv(Rp, wrench[0:3])
    gp[3:6] = wrench[3:6] - cross(wb, Iw + h)  # (h = 0: the numbers of I w)
    kinetic = 0.5 * mass_p * dot(dv, dv) + 0.5 * dot(wb, Iw)
    return Rp, w0, Mpp, gp, kinetic


def _top_chain(y, q, qd, o0, ncl, codes, Rp, w0, u_pin, Qb_l):
    """The chain from the pin (fixed in the payload) through the top joint.

    Translations along the payload-fixed joint frame, then rotations about a, b and n
    (elementary, in that order). Returns the chain origin ``Og``, its velocity Jacobian
    ``JvO`` and velocity-product acceleration ``aO``, the Jacobian ``Jw`` of the angular
    velocity ``w`` and its velocity-product acceleration ``ab``, and the strut frame
    ``Rf`` (columns n, a, b).
    """
    m_loc = 6 + ncl
    rp = mv(Rp, u_pin)
    Og = y[0:3] + rp
    Jw = np.zeros((3, m_loc))
    JvO = np.zeros((3, m_loc))
    for i in range(3):
        JvO[i, i] = 1.0
        for j in range(3):
            Jw[i, 3 + j] = Rp[i, j]
    JvO[:, 3:6] = -_skew_times(rp, Rp)
    w = w0.copy()
    ab = np.zeros(3)
    aO = cross(w, cross(w, rp))
    Rf = mm(Rp, Qb_l)
    for j in range(ncl):
        c = codes[o0 + j]
        if c < 3:
            e = Rf[:, c].copy()
            _prismatic(Og, JvO, aO, Jw, w, ab, e, q[o0 + j], qd[o0 + j], 6 + j)
    for c_rot in (3, 4, 5):
        for j in range(ncl):
            if codes[o0 + j] == c_rot:
                # bending_a -> a (1), bending_b -> b (2), torsion -> n (0)
                axis = (c_rot - 2) % 3
                e = Rf[:, axis].copy()
                rate = qd[o0 + j]
                ab = ab + rate * cross(w, e)
                w = w + rate * e
                for i in range(3):
                    Jw[i, 6 + j] += e[i]
                Rf = _rotate_local(Rf, axis, q[o0 + j])
    return Og, JvO, aO, Jw, w, ab, Rf


def _top_springs(Fgen, q, qd, o0, ncl, codes, top_k_l, top_c_l, potential):
    """The top joint's springs and dashpots into ``Fgen``; returns the potential energy."""
    for j in range(ncl):
        c = codes[o0 + j]
        if c < 6:
            Fgen[6 + j] -= top_k_l[c] * q[o0 + j] + top_c_l[c] * qd[o0 + j]
            potential += 0.5 * top_k_l[c] * q[o0 + j] ** 2
    return potential


def _strut_pieces(Og, JvO, aO, Jw, w, ab, n, strut_l, q, qd, o0, ncl, codes, Fgen, M, bias,
                  potential):
    """The strut's two pieces into ``M`` and ``bias``, and its compression spring.

    Moves the chain origin to the base end of the bottom piece (in place). Returns the
    pieces' CM velocity Jacobians and the potential energy.
    """
    L, kk, cc, eta_t, m_t, I_t, eta_b, m_b, I_b = (
        strut_l[0], strut_l[1], strut_l[2], strut_l[3], strut_l[4], strut_l[5],
        strut_l[6], strut_l[7], strut_l[8])
    Jv_t = _body(m_t, I_t, n, JvO, aO, Jw, w, ab, (1.0 - eta_t) * L * n, M, bias)
    # to the base end of the top piece, then back by the compression s
    _prismatic(Og, JvO, aO, Jw, w, ab, n, L, 0.0, -1)
    ks = -1
    for j in range(ncl):
        if codes[o0 + j] == 6:
            ks = j
    s, sd = q[o0 + ks], qd[o0 + ks]
    _prismatic(Og, JvO, aO, Jw, w, ab, -n, s, sd, 6 + ks)
    Fgen[6 + ks] -= kk * s + cc * sd
    potential += 0.5 * kk * s * s
    Jv_b = _body(m_b, I_b, n, JvO, aO, Jw, w, ab, -eta_b * L * n, M, bias)
    return Jv_t, Jv_b, potential


def _pieces_kinetic(Jv_t, Jv_b, Jw, n, u_loc, strut_l):
    """The kinetic energy of the strut's two pieces."""
    v_t = mv(Jv_t, u_loc)
    v_b = mv(Jv_b, u_loc)
    wl = mv(Jw, u_loc)
    return 0.5 * (strut_l[4] * dot(v_t, v_t) + strut_l[7] * dot(v_b, v_b)
                  + (strut_l[5] + strut_l[8]) * (dot(wl, wl) - dot(n, wl) ** 2))


def _base_springs(Og, JvO, Jw, Rf, u_loc, Ql, X0_l, base_k_l, base_c_l, Fgen, potential):
    """The base joint: springs and dashpots of the bottom piece against the ground.

    Adds their generalised forces to ``Fgen``; returns the joint's translation ``t``,
    rotation ``r`` (and rates ``td``, ``rd``), ``S = Ql^T Rf``, ``Gm`` (``rd = Gm
    Ql^T omega``), the force and couple on the ground and the potential energy.
    """
    t = tmv(Ql, Og - X0_l)
    td = tmv(Ql, mv(JvO, u_loc))
    S = tmm(Ql, Rf)
    r = 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])
    Gm = 0.5 * ((S[0, 0] + S[1, 1] + S[2, 2]) * np.eye(3) - S)
    rd = mv(Gm, tmv(Ql, mv(Jw, u_loc)))
    ft = np.empty(3)
    fr = np.empty(3)
    for i in range(3):
        ft[i] = base_k_l[i] * t[i] + base_c_l[i] * td[i]
        potential += 0.5 * base_k_l[i] * t[i] ** 2
    # rotation components in (n, a, b) order: torsion, bending_a, bending_b
    kr = (base_k_l[5], base_k_l[3], base_k_l[4])
    cr = (base_c_l[5], base_c_l[3], base_c_l[4])
    for i in range(3):
        fr[i] = kr[i] * r[i] + cr[i] * rd[i]
        potential += 0.5 * kr[i] * r[i] ** 2
    f_ground = mv(Ql, ft)
    tau_ground = mv(Ql, tmv(Gm, fr))
    Fgen -= tmv(JvO, f_ground) + tmv(Jw, tau_ground)
    return t, td, S, r, Gm, rd, f_ground, tau_ground, potential


def _constraint_rows(A, K, rhs, ncl, m_loc, rigid_l, Ql, JvO, Jw, w, aO, ab, S, Gm, t, td,
                     r, rd, baumgarte):
    """The rigid base components' rows: ``A`` (their Jacobian) and, in ``K`` and ``rhs``
    below the link's rows, ``A`` and the Baumgarte-stabilised acceleration condition."""
    QJv = tmm(Ql, JvO)
    GQJw = mm(Gm, tmm(Ql, Jw))
    wq = tmv(Ql, w)
    Sd = np.empty((3, 3))
    for j in range(3):
        col = cross(wq, S[:, j].copy())
        for i in range(3):
            Sd[i, j] = col[i]
    Gd = 0.5 * ((Sd[0, 0] + Sd[1, 1] + Sd[2, 2]) * np.eye(3) - Sd)
    bias_t = tmv(Ql, aO)
    bias_r = mv(Gm, tmv(Ql, ab)) + mv(Gd, wq)
    row = 0
    for c in range(6):
        if rigid_l[c] == 0:
            continue
        if c < 3:
            for j in range(m_loc):
                A[row, j] = QJv[c, j]
            cv, cdot, b = t[c], td[c], bias_t[c]
        else:
            k = (c - 2) % 3
            for j in range(m_loc):
                A[row, j] = GQJw[k, j]
            cv, cdot, b = r[k], rd[k], bias_r[k]
        gamma = -b - 2.0 * baumgarte * cdot - baumgarte * baumgarte * cv
        for j in range(ncl):
            K[ncl + row, j] = A[row, 6 + j]
            K[j, ncl + row] = A[row, 6 + j]
        for j in range(6):
            rhs[ncl + row, j] = A[row, j]
        rhs[ncl + row, 6] = gamma
        row += 1


def _link_solve(M, Fgen, bias, ncl, m_loc, rigid_l, Ql, JvO, Jw, w, aO, ab, S, Gm, t, td, r,
                rd, baumgarte):
    """Schur complement: the link's rows (and its loop-closure constraints) solved for
    given payload accelerations.

    Returns ``(ok, g_loc, rhs, A, nr)``: ``rhs`` holds, per link coordinate and then per
    multiplier, its dependence on the six payload accelerations (columns 0-5) and its
    value at zero payload acceleration (column 6); ``ok`` is False if singular.
    """
    nr = 0
    for c in range(6):
        nr += rigid_l[c]
    nk = ncl + nr
    g_loc = Fgen - bias
    K = np.zeros((nk, nk))
    rhs = np.zeros((nk, 7))
    for i in range(ncl):
        for j in range(ncl):
            K[i, j] = M[6 + i, 6 + j]
        for j in range(6):
            rhs[i, j] = M[6 + i, j]
        rhs[i, 6] = g_loc[6 + i]
    A = np.zeros((nr, m_loc))
    if nr > 0:
        _constraint_rows(A, K, rhs, ncl, m_loc, rigid_l, Ql, JvO, Jw, w, aO, ab, S, Gm, t,
                         td, r, rd, baumgarte)
        ok = lu_solve(K, rhs, nk, 7)
    else:
        ok = cholesky_solve(K, rhs, ncl, 7)
    return ok, g_loc, rhs, A, nr


def _condense(M, A, g_loc, rhs, ncl, nr, Mpp, gp):
    """Payload rows: ``M_pp z + M_pl q'' + A_p^T lambda = g_p`` with the link solved."""
    for i in range(6):
        gp[i] += g_loc[i]
        for j in range(6):
            Mpp[i, j] += M[i, j]
        for k in range(ncl):
            gp[i] -= M[i, 6 + k] * rhs[k, 6]
            for j in range(6):
                Mpp[i, j] -= M[i, 6 + k] * rhs[k, j]
        for k in range(nr):
            gp[i] -= A[k, i] * rhs[ncl + k, 6]
            for j in range(6):
                Mpp[i, j] -= A[k, i] * rhs[ncl + k, j]


def _keep_link(li, o0, ncl, nr, rhs, Og, Gm, link_X1, link_X2, lam_X1, lam_X2, lam_O, lam_G):
    """Keep the link's solution (for its accelerations and its reactions, once z is known)."""
    for k in range(ncl):
        link_X2[o0 + k] = rhs[k, 6]
        for j in range(6):
            link_X1[o0 + k, j] = rhs[k, j]
    for k in range(nr):
        lam_X2[li, k] = rhs[ncl + k, 6]
        for j in range(6):
            lam_X1[li, k, j] = rhs[ncl + k, j]
    for i in range(3):
        lam_O[li, i] = Og[i]
        for j in range(3):
            lam_G[li, i, j] = Gm[i, j]


def _rigid_reactions(z, Q, G, base_rigid, lam_X1, lam_X2, lam_O, lam_G, base_force,
                     base_moment, couples):
    """Add the reactions of the rigid base components (lambda, in the joint frame)."""
    for li in range(base_rigid.shape[0]):
        row = 0
        ft = np.zeros(3)
        fr = np.zeros(3)
        for c in range(6):
            if base_rigid[li, c] == 0:
                continue
            lam = lam_X2[li, row]
            for j in range(6):
                lam -= lam_X1[li, row, j] * z[j]
            if c < 3:
                ft[c] = lam
            else:
                fr[(c - 2) % 3] = lam
            row += 1
        if row > 0:
            Ql = Q[li]
            f_ground = mv(Ql, ft)
            tau_ground = mv(Ql, tmv(lam_G[li], fr))
            base_force += f_ground
            base_moment += cross(lam_O[li] - G, f_ground)
            couples += tau_ground


def _rates(y, z, nc, link_X1, link_X2, out):
    """``y'`` into ``out`` from the payload accelerations ``z``."""
    out[0:3] = y[6 + nc:9 + nc]
    angle_rates(y[3:6], y[9 + nc:12 + nc], out, 3)
    for j in range(nc):
        out[6 + j] = y[12 + nc + j]
    out[6 + nc:12 + nc] = z
    for j in range(nc):
        s = link_X2[j]
        for i in range(6):
            s -= link_X1[j, i] * z[i]
        out[12 + nc + j] = s


def compliant_eval(y, wrench, out, outputs, energy, mode, mass_p, inertia, R0, free, u_body,
                   Qb, Q, X0, strut, top_k, top_c, top_rigid, base_k, base_c, codes,
                   offsets, G, joint_moments, base_rigid, baumgarte, h):
    """Right-hand side, base outputs and energy of the compliant-joint chains, one state.

    State ``[d (3), alpha (3), q (nc), d' (3), omega^b (3), q' (nc)]``; ``codes[j]`` is
    the joint component of link coordinate j (0-5 the top joint's ``COMPONENTS``, 6
    the strut compression), ``offsets[li]:offsets[li + 1]`` link l's coordinates.
    ``mode`` 0: ``out`` = y'; 1: also ``outputs`` (6) = base force and moment about G;
    2: only ``outputs`` and ``energy[0]`` (no solve; without the reactions of rigid base
    components). Rigid base components (``base_rigid``) are loop-closure constraints,
    imposed on the accelerations with Baumgarte stabilisation (rate ``baumgarte``,
    rad/s, critically damped); their multipliers are reactions on the ground. ``h`` (3):
    the rigid rotors' angular momentum relative to the payload (body frame, the gyrostat
    term of its Euler equation; the kinetic energy is the relative one, ``w . I w / 2``,
    which a free gyrostat conserves). Returns False if a (constrained) mass matrix is
    singular.
    """
    nc = codes.shape[0]
    nl = u_body.shape[0]
    q = y[6:6 + nc]
    qd = y[12 + nc:12 + 2 * nc]
    Rp, w0, Mpp, gp, kinetic = _payload_terms(y, wrench, mass_p, inertia, R0, nc, h)
    potential = 0.0
    base_force = np.zeros(3)
    base_moment = np.zeros(3)
    couples = np.zeros(3)
    link_X1 = np.zeros((nc, 6))
    link_X2 = np.zeros(nc)
    lam_X1 = np.zeros((nl, 6, 6))
    lam_X2 = np.zeros((nl, 6))
    lam_O = np.zeros((nl, 3))
    lam_G = np.zeros((nl, 3, 3))
    for li in range(nl):
        o0, o1 = offsets[li], offsets[li + 1]
        ncl = o1 - o0
        m_loc = 6 + ncl
        Fgen = np.zeros(m_loc)
        Og, JvO, aO, Jw, w, ab, Rf = _top_chain(y, q, qd, o0, ncl, codes, Rp, w0, u_body[li],
                                                Qb[li])
        potential = _top_springs(Fgen, q, qd, o0, ncl, codes, top_k[li], top_c[li], potential)
        n = Rf[:, 0].copy()
        M = np.zeros((m_loc, m_loc))
        bias = np.zeros(m_loc)
        u_loc = np.zeros(m_loc)
        u_loc[0:3] = y[6 + nc:9 + nc]
        u_loc[3:6] = y[9 + nc:12 + nc]
        for j in range(ncl):
            u_loc[6 + j] = qd[o0 + j]
        Jv_t, Jv_b, potential = _strut_pieces(Og, JvO, aO, Jw, w, ab, n, strut[li], q, qd, o0,
                                              ncl, codes, Fgen, M, bias, potential)
        if mode == 2:
            kinetic += _pieces_kinetic(Jv_t, Jv_b, Jw, n, u_loc, strut[li])
        t, td, S, r, Gm, rd, f_ground, tau_ground, potential = _base_springs(
            Og, JvO, Jw, Rf, u_loc, Q[li], X0[li], base_k[li], base_c[li], Fgen, potential)
        base_force += f_ground
        base_moment += cross(Og - G, f_ground)
        couples += tau_ground
        if mode < 2:
            ok, g_loc, rhs, A, nr = _link_solve(M, Fgen, bias, ncl, m_loc, base_rigid[li],
                                                Q[li], JvO, Jw, w, aO, ab, S, Gm, t, td, r,
                                                rd, baumgarte)
            if not ok:
                return False
            _condense(M, A, g_loc, rhs, ncl, nr, Mpp, gp)
            _keep_link(li, o0, ncl, nr, rhs, Og, Gm, link_X1, link_X2, lam_X1, lam_X2,
                       lam_O, lam_G)
    energy[0] = kinetic + potential
    z = np.empty(6)
    if mode < 2:
        if not payload_solve(Mpp, gp, Rp, free, z):
            return False
        _rigid_reactions(z, Q, G, base_rigid, lam_X1, lam_X2, lam_O, lam_G, base_force,
                         base_moment, couples)
    for i in range(3):
        outputs[i] = base_force[i]
        outputs[3 + i] = base_moment[i] + (couples[i] if joint_moments else 0.0)
    if mode == 2:
        return True
    _rates(y, z, nc, link_X1, link_X2, out)
    return True
