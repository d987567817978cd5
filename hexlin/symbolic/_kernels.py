"""Loop kernels of the time-domain right-hand sides, written for numba (and plain Python).

This file is not imported as a module of its own: :func:`hexlin.symbolic.codegen.compiled`
appends its text to the scalar strut functions generated from the SymPy link equations
(``strut_pin_slider``, ``strut_pin_pin``) and compiles the whole with numba, or runs it
as plain Python when numba is unavailable. Nothing here repeats the strut physics;
it is the payload's Newton-Euler assembly of :class:`hexlin.timedomain.NonlinearModel`
(explicit 3x3 products and a small Cholesky solve, one state at a time) and the
Newton-Euler equations of the compliant-joint chains of
:class:`hexlin.timedomain.CompliantNonlinearModel` (see its docstring for the model).
Only ``math`` and numpy arrays are used, so numba compiles everything in nopython mode.
"""

import math

import numpy as np


def mm(A, B):
    """``A B`` by loops (BLAS calls cost more than the arithmetic at these sizes)."""
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            if a != 0.0:
                for j in range(B.shape[1]):
                    out[i, j] += a * B[k, j]
    return out


def tmm(A, B):
    """``A^T B`` by loops."""
    out = np.zeros((A.shape[1], B.shape[1]))
    for k in range(A.shape[0]):
        for i in range(A.shape[1]):
            a = A[k, i]
            if a != 0.0:
                for j in range(B.shape[1]):
                    out[i, j] += a * B[k, j]
    return out


def mv(A, x):
    """``A x`` by loops."""
    out = np.zeros(A.shape[0])
    for i in range(A.shape[0]):
        s = 0.0
        for k in range(A.shape[1]):
            s += A[i, k] * x[k]
        out[i] = s
    return out


def tmv(A, x):
    """``A^T x`` by loops."""
    out = np.zeros(A.shape[1])
    for k in range(A.shape[0]):
        for i in range(A.shape[1]):
            out[i] += A[k, i] * x[k]
    return out


def dot(a, b):
    """``a . b`` by a loop."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


def rotation_321(alpha, R):
    """3-2-1 Tait-Bryan rotation ``Rz(psi) Ry(theta) Rx(phi)`` into R."""
    cA, cB, cC = math.cos(alpha[0]), math.cos(alpha[1]), math.cos(alpha[2])
    sA, sB, sC = math.sin(alpha[0]), math.sin(alpha[1]), math.sin(alpha[2])
    R[0, 0] = cA * cB
    R[0, 1] = cA * sB * sC - sA * cC
    R[0, 2] = cA * sB * cC + sA * sC
    R[1, 0] = sA * cB
    R[1, 1] = sA * sB * sC + cA * cC
    R[1, 2] = sA * sB * cC - cA * sC
    R[2, 0] = -sB
    R[2, 1] = cB * sC
    R[2, 2] = cB * cC


def rotation_321_change(alpha, D):
    """``rotation_321(alpha) - E`` into D, without cancellation (``cos x - 1 = -2 sin^2(x/2)``
    on the diagonal; as :func:`hexlin.kinematics.rotation_321_change`)."""
    cA, cB, cC = math.cos(alpha[0]), math.cos(alpha[1]), math.cos(alpha[2])
    sA, sB, sC = math.sin(alpha[0]), math.sin(alpha[1]), math.sin(alpha[2])
    vA = -2.0 * math.sin(0.5 * alpha[0]) ** 2
    vB = -2.0 * math.sin(0.5 * alpha[1]) ** 2
    vC = -2.0 * math.sin(0.5 * alpha[2]) ** 2
    D[0, 0] = vA * cB + vB
    D[0, 1] = cA * sB * sC - sA * cC
    D[0, 2] = cA * sB * cC + sA * sC
    D[1, 0] = sA * cB
    D[1, 1] = sA * sB * sC + vA * cC + vC
    D[1, 2] = sA * sB * cC - cA * sC
    D[2, 0] = -sB
    D[2, 1] = cB * sC
    D[2, 2] = vB * cC + vC


def angle_rates(alpha, w, out, offset):
    """``alpha' = B(alpha)^-1 omega^b`` into ``out[offset:offset + 3]``."""
    cC, sC = math.cos(alpha[2]), math.sin(alpha[2])
    psi_dot = (sC * w[1] + cC * w[2]) / math.cos(alpha[1])
    out[offset] = psi_dot
    out[offset + 1] = cC * w[1] - sC * w[2]
    out[offset + 2] = w[0] + math.sin(alpha[1]) * psi_dot


def cholesky_solve(A, B, n, m):
    """Solve ``A X = B`` in place (A: n x n SPD, overwritten; B: n x m -> X). False if singular
    (a pivot not above 1e-14 of the largest diagonal entry: a coordinate without mass leaves
    round-off of either sign there, not an exact zero)."""
    scale = 0.0
    for j in range(n):
        scale = max(scale, abs(A[j, j]))
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        if not s > 1e-14 * scale:
            return False
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for c in range(m):
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s -= A[i, k] * B[k, c]
            B[i, c] = s / A[i, i]
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for k in range(i + 1, n):
                s -= A[k, i] * B[k, c]
            B[i, c] = s / A[i, i]
    return True


def lu_solve(A, B, n, m):
    """Solve ``A X = B`` in place by Gaussian elimination with partial pivoting.

    A (n x n, overwritten) may be indefinite (a constrained mass matrix); B (n x m) -> X.
    Returns False if A is singular.
    """
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    for k in range(n):
        p = k
        for i in range(k + 1, n):
            if abs(A[i, k]) > abs(A[p, k]):
                p = i
        if not abs(A[p, k]) > 1e-14 * scale:
            return False
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
            for j in range(m):
                B[k, j], B[p, j] = B[p, j], B[k, j]
        for i in range(k + 1, n):
            f = A[i, k] / A[k, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                for j in range(m):
                    B[i, j] -= f * B[k, j]
    for c in range(m):
        for i in range(n - 1, -1, -1):
            s = B[i, c]
            for j in range(i + 1, n):
                s -= A[i, j] * B[j, c]
            B[i, c] = s / A[i, i]
    return True


def payload_solve(mass, g, R, free, z):
    """``z`` from ``mass z = g`` restricted to the free motions (guides, see NonlinearModel).

    ``free`` (6,) is 1 for a free motion: translation i, or rotation about space axis j
    (``omega^b' = R^T e_j zeta``).
    """
    nf = 0
    for i in range(6):
        if free[i] > 0.5:
            nf += 1
    if nf == 6:  # no locks: the plain solve
        A = mass.copy()
        b = np.empty((6, 1))
        for i in range(6):
            b[i, 0] = g[i]
        if not cholesky_solve(A, b, 6, 1):
            return False
        for i in range(6):
            z[i] = b[i, 0]
        return True
    N = np.zeros((6, nf))
    col = 0
    for i in range(3):
        if free[i] > 0.5:
            N[i, col] = 1.0
            col += 1
    for j in range(3):
        if free[3 + j] > 0.5:
            for r in range(3):
                N[3 + r, col] = R[j, r]
            col += 1
    A = tmm(N, mm(mass, N))
    b = np.zeros((nf, 1))
    for c in range(nf):
        s = 0.0
        for i in range(6):
            s += N[i, c] * g[i]
        b[c, 0] = s
    if not cholesky_solve(A, b, nf, 1):
        return False
    for i in range(6):
        s = 0.0
        for c in range(nf):
            s += N[i, c] * b[c, 0]
        z[i] = s
    return True


def ideal_rhs(y, wrench, out, pins, u_body, R0, rotated, mass_p, inertia, kinds, params,
              pre, free):
    """``y'`` (12) of the ideal-joint model for one state ``y`` (NonlinearModel.rhs).

    ``kinds[li]`` is 0 for a pin-slider link and 1 for pin-pin; ``params[li]`` its
    :data:`hexlin.symbolic.links.PARAMETERS`, ``pre[li]`` the parameter-only
    subexpressions of its boundary condition (``strut_pre_*``). Returns False if the
    mass matrix is not positive definite.
    """
    nl = pins.shape[1]
    change = np.empty((3, 3))
    rotation_321_change(y[3:6], change)  # R_rel - E: pin displacements without cancellation
    Rrel = change.copy()
    for i in range(3):
        Rrel[i, i] += 1.0
    if rotated:
        R = mm(R0, Rrel)
    else:
        R = Rrel
    turned = np.empty(3)
    w = y[9:12]
    mass = np.zeros((6, 6))
    g = np.zeros(6)
    strut = np.empty(12)
    u = np.empty(3)
    v = np.empty(3)
    kappa = np.empty(3)
    Q = np.empty((3, 3))
    Ms = np.empty((3, 3))
    F = np.empty(3)
    MsQ = np.empty((3, 3))
    for li in range(nl):
        b0, b1, b2 = u_body[0, li], u_body[1, li], u_body[2, li]
        # w x u_b and w x (w x u_b) in the body frame
        c0 = w[1] * b2 - w[2] * b1
        c1 = w[2] * b0 - w[0] * b2
        c2 = w[0] * b1 - w[1] * b0
        e0 = w[1] * c2 - w[2] * c1
        e1 = w[2] * c0 - w[0] * c2
        e2 = w[0] * c1 - w[1] * c0
        # R_hat u_b - P_0 = R0 (R_rel - E) u_b
        for i in range(3):
            turned[i] = change[i, 0] * b0 + change[i, 1] * b1 + change[i, 2] * b2
        if rotated:
            t0, t1, t2 = turned[0], turned[1], turned[2]
            for i in range(3):
                turned[i] = R0[i, 0] * t0 + R0[i, 1] * t1 + R0[i, 2] * t2
        for i in range(3):
            u[i] = y[i] + turned[i]
            v[i] = y[6 + i] + R[i, 0] * c0 + R[i, 1] * c1 + R[i, 2] * c2
            kappa[i] = R[i, 0] * e0 + R[i, 1] * e1 + R[i, 2] * e2
            # Q = R [u_b x]
            Q[i, 0] = R[i, 1] * b2 - R[i, 2] * b1
            Q[i, 1] = R[i, 2] * b0 - R[i, 0] * b2
            Q[i, 2] = R[i, 0] * b1 - R[i, 1] * b0
        if kinds[li] < 0.5:
            strut_pin_slider(params[li], pre[li], u, v, strut)  # noqa: F821 (generated)
        else:
            strut_pin_pin(params[li], pre[li], u, v, strut)  # noqa: F821 (generated)
        for i in range(3):
            for j in range(3):
                Ms[i, j] = strut[3 * i + j]
        for i in range(3):
            F[i] = (Ms[i, 0] * kappa[0] + Ms[i, 1] * kappa[1] + Ms[i, 2] * kappa[2]
                    + strut[9 + i])
            for j in range(3):
                MsQ[i, j] = Ms[i, 0] * Q[0, j] + Ms[i, 1] * Q[1, j] + Ms[i, 2] * Q[2, j]
        for i in range(3):
            g[i] -= F[i]
            g[3 + i] += Q[0, i] * F[0] + Q[1, i] * F[1] + Q[2, i] * F[2]
            for j in range(3):
                mass[i, j] += Ms[i, j]
                mass[i, 3 + j] -= MsQ[i, j]
                mass[3 + i, 3 + j] += Q[0, i] * MsQ[0, j] + Q[1, i] * MsQ[1, j] \
                    + Q[2, i] * MsQ[2, j]
    for i in range(3):
        mass[i, i] += mass_p
        for j in range(3):
            mass[3 + i, j] = mass[j, 3 + i]
            mass[3 + i, 3 + j] += inertia[i, j]
    Iw0 = inertia[0, 0] * w[0] + inertia[0, 1] * w[1] + inertia[0, 2] * w[2]
    Iw1 = inertia[1, 0] * w[0] + inertia[1, 1] * w[1] + inertia[1, 2] * w[2]
    Iw2 = inertia[2, 0] * w[0] + inertia[2, 1] * w[1] + inertia[2, 2] * w[2]
    for i in range(3):
        g[i] += R[i, 0] * wrench[0] + R[i, 1] * wrench[1] + R[i, 2] * wrench[2]
    g[3] += wrench[3] - (w[1] * Iw2 - w[2] * Iw1)
    g[4] += wrench[4] - (w[2] * Iw0 - w[0] * Iw2)
    g[5] += wrench[5] - (w[0] * Iw1 - w[1] * Iw0)
    z = np.empty(6)
    if not payload_solve(mass, g, R, free, z):
        return False
    for i in range(3):
        out[i] = y[6 + i]
    angle_rates(y[3:6], w, out, 3)
    for i in range(6):
        out[6 + i] = z[i]
    return True


# -- compliant joints ----------------------------------------------------------------

def _rotate_local(Rf, axis, angle):
    """``Rf @ Rot(local axis, angle)`` (axis 0, 1, 2 = the frame's n, a, b)."""
    c, s = math.cos(angle), math.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out = Rf.copy()
    for r in range(3):
        out[r, i] = c * Rf[r, i] + s * Rf[r, j]
        out[r, j] = -s * Rf[r, i] + c * Rf[r, j]
    return out


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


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
    extra = _cross(ab, step) + _cross(w, _cross(w, step))
    for i in range(3):
        Og[i] += step[i]
        aO[i] += extra[i]
    if k >= 0:
        we = _cross(w, e)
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
    a = aO + _cross(ab, r) + _cross(w, _cross(w, r))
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
    tq = Ia + _cross(w, Iw)
    for c in range(nm):
        bias[c] += m * (Jv[0, c] * a[0] + Jv[1, c] * a[1] + Jv[2, c] * a[2]) \
            + Jw[0, c] * tq[0] + Jw[1, c] * tq[1] + Jw[2, c] * tq[2]
    return Jv


def compliant_eval(y, wrench, out, outputs, energy, mode, mass_p, inertia, R0, free, u_body,
                   Qb, Q, X0, strut, top_k, top_c, top_rigid, base_k, base_c, codes,
                   offsets, G, joint_moments, base_rigid, baumgarte):
    """Right-hand side, base outputs and energy of the compliant-joint chains, one state.

    State ``[d (3), alpha (3), q (nc), d' (3), omega^b (3), q' (nc)]``; ``codes[j]`` is
    the joint component of link coordinate j (0-5 the top joint's ``COMPONENTS``, 6
    the strut compression), ``offsets[li]:offsets[li + 1]`` link l's coordinates.
    ``mode`` 0: ``out`` = y'; 1: also ``outputs`` (6) = base force and moment about G;
    2: only ``outputs`` and ``energy[0]`` (no solve; without the reactions of rigid base
    components). Rigid base components (``base_rigid``) are loop-closure constraints,
    imposed on the accelerations with Baumgarte stabilisation (rate ``baumgarte``,
    rad/s, critically damped); their multipliers are reactions on the ground. Returns
    False if a (constrained) mass matrix is singular.
    """
    nc = codes.shape[0]
    nl = u_body.shape[0]
    alpha = y[3:6]
    q = y[6:6 + nc]
    dv = y[6 + nc:9 + nc]
    wb = y[9 + nc:12 + nc]
    qd = y[12 + nc:12 + 2 * nc]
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
    gp[3:6] = wrench[3:6] - _cross(wb, Iw)
    kinetic = 0.5 * mass_p * dot(dv, dv) + 0.5 * dot(wb, Iw)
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
        L, kk, cc, eta_t, m_t, I_t, eta_b, m_b, I_b = (
            strut[li, 0], strut[li, 1], strut[li, 2], strut[li, 3], strut[li, 4], strut[li, 5],
            strut[li, 6], strut[li, 7], strut[li, 8])
        Fgen = np.zeros(m_loc)
        # the chain starts at the pin, fixed in the payload
        rp = mv(Rp, u_body[li])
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
        aO = _cross(w, _cross(w, rp))
        Rf = mm(Rp, Qb[li])
        # top joint: translations along the payload-fixed joint frame, then rotations
        # about a, b and n (elementary, in that order)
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
                    ab = ab + rate * _cross(w, e)
                    w = w + rate * e
                    for i in range(3):
                        Jw[i, 6 + j] += e[i]
                    Rf = _rotate_local(Rf, axis, q[o0 + j])
        for j in range(ncl):
            c = codes[o0 + j]
            if c < 6:
                Fgen[6 + j] -= top_k[li, c] * q[o0 + j] + top_c[li, c] * qd[o0 + j]
                potential += 0.5 * top_k[li, c] * q[o0 + j] ** 2
        n = Rf[:, 0].copy()
        M = np.zeros((m_loc, m_loc))
        bias = np.zeros(m_loc)
        u_loc = np.zeros(m_loc)
        u_loc[0:3] = dv
        u_loc[3:6] = wb
        for j in range(ncl):
            u_loc[6 + j] = qd[o0 + j]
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
        if mode == 2:
            v_t = mv(Jv_t, u_loc)
            v_b = mv(Jv_b, u_loc)
            wl = mv(Jw, u_loc)
            kinetic += 0.5 * (m_t * dot(v_t, v_t) + m_b * dot(v_b, v_b)
                              + (I_t + I_b) * (dot(wl, wl) - dot(n, wl) ** 2))
        # base joint: springs and dashpots of the bottom piece against the ground
        Ql = Q[li]
        t = tmv(Ql, Og - X0[li])
        td = tmv(Ql, mv(JvO, u_loc))
        S = tmm(Ql, Rf)
        r = 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])
        Gm = 0.5 * ((S[0, 0] + S[1, 1] + S[2, 2]) * np.eye(3) - S)
        rd = mv(Gm, tmv(Ql, mv(Jw, u_loc)))
        ft = np.empty(3)
        fr = np.empty(3)
        for i in range(3):
            ft[i] = base_k[li, i] * t[i] + base_c[li, i] * td[i]
            potential += 0.5 * base_k[li, i] * t[i] ** 2
        # rotation components in (n, a, b) order: torsion, bending_a, bending_b
        kr = (base_k[li, 5], base_k[li, 3], base_k[li, 4])
        cr = (base_c[li, 5], base_c[li, 3], base_c[li, 4])
        for i in range(3):
            fr[i] = kr[i] * r[i] + cr[i] * rd[i]
            potential += 0.5 * kr[i] * r[i] ** 2
        f_ground = mv(Ql, ft)
        tau_ground = mv(Ql, tmv(Gm, fr))
        Fgen -= tmv(JvO, f_ground) + tmv(Jw, tau_ground)
        base_force += f_ground
        base_moment += _cross(Og - G, f_ground)
        couples += tau_ground
        if mode < 2:
            # Schur complement: the link's rows (and its loop-closure constraints) solved
            # for given payload accelerations
            nr = 0
            for c in range(6):
                nr += base_rigid[li, c]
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
                QJv = tmm(Ql, JvO)
                GQJw = mm(Gm, tmm(Ql, Jw))
                wq = tmv(Ql, w)
                Sd = np.empty((3, 3))
                for j in range(3):
                    col = _cross(wq, S[:, j].copy())
                    for i in range(3):
                        Sd[i, j] = col[i]
                Gd = 0.5 * ((Sd[0, 0] + Sd[1, 1] + Sd[2, 2]) * np.eye(3) - Sd)
                bias_t = tmv(Ql, aO)
                bias_r = mv(Gm, tmv(Ql, ab)) + mv(Gd, wq)
                row = 0
                for c in range(6):
                    if base_rigid[li, c] == 0:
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
                if not lu_solve(K, rhs, nk, 7):
                    return False
            elif not cholesky_solve(K, rhs, ncl, 7):
                return False
            # payload rows: M_pp z + M_pl q'' + A_p^T lambda = g_p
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
    energy[0] = kinetic + potential
    z = np.empty(6)
    if mode < 2:
        if not payload_solve(Mpp, gp, Rp, free, z):
            return False
        # reactions of the rigid base components (lambda, in the joint frame)
        for li in range(nl):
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
                base_moment += _cross(lam_O[li] - G, f_ground)
                couples += tau_ground
    for i in range(3):
        outputs[i] = base_force[i]
        outputs[3 + i] = base_moment[i] + (couples[i] if joint_moments else 0.0)
    if mode == 2:
        return True
    out[0:3] = dv
    angle_rates(alpha, wb, out, 3)
    for j in range(nc):
        out[6 + j] = qd[j]
    out[6 + nc:12 + nc] = z
    for j in range(nc):
        s = link_X2[j]
        for i in range(6):
            s -= link_X1[j, i] * z[i]
        out[12 + nc + j] = s
    return True


def ideal_rhs_ramped(t, y, data):
    """:func:`ideal_rhs` under the ramped sine, with the model packed in one array.

    One call from the integrator with three arguments (numba's dispatch cost grows with
    the number of array arguments). ``data = [amplitudes (6), w, t_r, n_links, n_pre,
    kinds (n_links), R0 (9), m, I (9), free (6), rotated, pins (3 n), u_body (3 n),
    params (18 n), pre (n_pre n)]`` (packed by ``NonlinearModel.ramped_rhs``). The
    wrench is ``amplitudes * sin^2(pi t / (2 t_r)) sin(w t)`` for ``t < t_r``, then
    ``amplitudes * sin(w t)`` (``t_r = 0``: no ramp).
    """
    w, tr = data[6], data[7]
    nl, npre = int(data[8]), int(data[9])
    kinds = data[10:10 + nl]  # 0.0 pin-slider, 1.0 pin-pin
    o = 10 + nl
    R0 = data[o:o + 9].reshape((3, 3))
    mass_p = data[o + 9]
    inertia = data[o + 10:o + 19].reshape((3, 3))
    free = data[o + 19:o + 25]
    rotated = data[o + 25] > 0.5
    o += 26
    pins = data[o:o + 3 * nl].reshape((3, nl))
    o += 3 * nl
    u_body = data[o:o + 3 * nl].reshape((3, nl))
    o += 3 * nl
    params = data[o:o + 18 * nl].reshape((nl, 18))
    o += 18 * nl
    pre = data[o:o + npre * nl].reshape((nl, npre))
    if t < tr and tr > 0.0:
        scale = math.sin(math.pi * t / (2.0 * tr)) ** 2 * math.sin(w * t)
    else:
        scale = math.sin(w * t)
    wrench = np.empty(6)
    for i in range(6):
        wrench[i] = data[i] * scale
    out = np.empty(12)
    if not ideal_rhs(y, wrench, out, pins, u_body, R0, rotated, mass_p, inertia, kinds,
                     params, pre, free):
        out[:] = np.nan
    return out
