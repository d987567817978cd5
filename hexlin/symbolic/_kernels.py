"""Loop kernels of the time-domain right-hand sides, written for numba (and plain Python).

This file is not imported as a module of its own: :func:`hexlin.symbolic.codegen.compiled`
appends its text (and that of :mod:`hexlin.symbolic._kernels_compliant`) to the scalar
strut functions generated from the SymPy link equations (``strut_pin_slider``,
``strut_pin_pin``) and compiles the whole with numba, or runs it as plain Python when
numba is unavailable. Nothing here repeats the strut physics; it is the loop algebra
(explicit small products, Cholesky and LU solves) and the payload's Newton-Euler assembly
of :class:`hexlin.timedomain.NonlinearModel`, one state at a time; the compliant-joint
chains are in :mod:`hexlin.symbolic._kernels_compliant`. Only ``math`` and numpy arrays
are used, so numba compiles everything in nopython mode.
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
    """``A^T B`` by loops (the same sums, in the same order, as :func:`mm` of the view)."""
    return mm(A.T, B)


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
    """``A^T x`` by loops (as :func:`mv` of the transposed view)."""
    return mv(A.T, x)


def dot(a, b):
    """``a . b`` by a loop."""
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


def cross(a, b):
    """``a x b`` of two 3-vectors."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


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


def back_substitute(U, B, n, c):
    """Solve ``U x = B[:, c]`` in place for an upper-triangular U (n x n)."""
    for i in range(n - 1, -1, -1):
        s = B[i, c]
        for k in range(i + 1, n):
            s -= U[i, k] * B[k, c]
        B[i, c] = s / U[i, i]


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
        back_substitute(A.T, B, n, c)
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
        back_substitute(A, B, n, c)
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


#: Entries of one rotor on its bearings in :func:`bearing_rotor`'s ``rotor`` row.
ROTOR_ENTRIES = 37


def bearing_rotor(y, j, R, rotor, g, mass, out):
    """A rotor on its bearings, one state (``BearingRotor.terms`` of
    :mod:`hexlin.timedomain.rotor_bodies`, whose docstring has the equations).

    Adds its wrench on the housing to the payload's ``g`` (space force, body torque) and,
    with its speed loop, ``J_p b b^T`` to the payload's ``mass``; writes the rotor's
    twelve rates to ``out[j:j + 12]`` (states ``y[j:j + 12]``: CM displacement, its rate,
    the change of the axis, its rate; ``R`` the payload's attitude). ``rotor`` is
    ``[m, I_t, J_p, Omega, free_spin, p (3, body), axis (3, body), rest CM (3, space),
    a0 (3, space), K (9, body), C (9, body), k_rocking, c_rocking]``.
    """
    m_r, inertia_t, polar, speed = rotor[0], rotor[1], rotor[2], rotor[3]
    free_spin = rotor[4] > 0.5
    p, axis, rest, a0 = rotor[5:8], rotor[8:11], rotor[11:14], rotor[14:17]
    K, C = rotor[17:26].reshape((3, 3)), rotor[26:35].reshape((3, 3))
    kt, ct = rotor[35], rotor[36]
    w = y[9:12]
    ws = mv(R, w)
    ps = mv(R, p)
    w_x_p = cross(ws, ps)
    delta, delta_v, a = np.empty(3), np.empty(3), np.empty(3)
    for i in range(3):
        delta[i] = y[j + i] + rest[i] - y[i] - ps[i]
        delta_v[i] = y[j + 3 + i] - y[6 + i] - w_x_p[i]
        a[i] = a0[i] + y[j + 6 + i]
    av = y[j + 9:j + 12]
    dh = tmv(R, delta)                                     # the bearing in the housing frame
    dh_v = tmv(R, delta_v) - cross(w, dh)
    force = -mv(R, mv(K, dh) + mv(C, dh_v))                # on the rotor, space frame
    ah = tmv(R, a)
    ah_v = tmv(R, av) - cross(w, ah)
    torque = -mv(R, kt * cross(axis, ah) + ct * cross(axis, ah_v))
    along = dot(torque, a)
    s = speed if free_spin else dot(a, ws) + speed
    X = (torque - along * a - polar * s * av) / inertia_t  # a x a''
    a_dd = cross(X, a) - dot(av, av) * a
    if free_spin:  # no speed loop: the bearing passes no torque about the axis
        body = tmv(R, -cross(ps, force) - (torque - along * a))
    else:  # the speed loop's -tau a, its omega_p' part in the mass
        body = tmv(R, -cross(ps, force) - torque) - (polar * dot(av, ws) - along) * ah
        for i in range(3):
            for k in range(3):
                mass[3 + i, 3 + k] += polar * ah[i] * ah[k]
    for i in range(3):
        g[i] -= force[i]
        g[3 + i] += body[i]
        out[j + i] = y[j + 3 + i]
        out[j + 3 + i] = force[i] / m_r
        out[j + 6 + i] = av[i]
        out[j + 9 + i] = a_dd[i]


def ideal_rhs(y, wrench, out, pins, u_body, R0, rotated, mass_p, inertia, kinds, params,
              pre, free, h, rotors):
    """``y'`` (12) of the ideal-joint model for one state ``y`` (NonlinearModel.rhs).

    ``kinds[li]`` is 0 for a pin-slider link and 1 for pin-pin; ``params[li]`` its
    :data:`hexlin.symbolic.links.PARAMETERS`, ``pre[li]`` the parameter-only
    subexpressions of its boundary condition (``strut_pre_*``); ``h`` (3) the rigid
    rotors' angular momentum relative to the payload (body frame): Euler's equation of a
    gyrostat, ``I w' = tau - w x (I w + h)`` (``h = 0``: the same operations' results as
    without it); ``rotors`` (n_r, :data:`ROTOR_ENTRIES`) the rotors on their bearings
    (:func:`bearing_rotor`, twelve more states and rates each). Returns False if the mass
    matrix is not positive definite.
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
    # I w + h (x + 0.0 is x: without rotors the numbers are those of I w)
    Iw0 = inertia[0, 0] * w[0] + inertia[0, 1] * w[1] + inertia[0, 2] * w[2] + h[0]
    Iw1 = inertia[1, 0] * w[0] + inertia[1, 1] * w[1] + inertia[1, 2] * w[2] + h[1]
    Iw2 = inertia[2, 0] * w[0] + inertia[2, 1] * w[1] + inertia[2, 2] * w[2] + h[2]
    for i in range(3):
        g[i] += R[i, 0] * wrench[0] + R[i, 1] * wrench[1] + R[i, 2] * wrench[2]
    g[3] += wrench[3] - (w[1] * Iw2 - w[2] * Iw1)
    g[4] += wrench[4] - (w[2] * Iw0 - w[0] * Iw2)
    g[5] += wrench[5] - (w[0] * Iw1 - w[1] * Iw0)
    for ri in range(rotors.shape[0]):
        bearing_rotor(y, 12 + 12 * ri, R, rotors[ri], g, mass, out)
    z = np.empty(6)
    if not payload_solve(mass, g, R, free, z):
        return False
    for i in range(3):
        out[i] = y[6 + i]
    angle_rates(y[3:6], w, out, 3)
    for i in range(6):
        out[6 + i] = z[i]
    return True


def ideal_rhs_ramped(t, y, data):
    """:func:`ideal_rhs` under the ramped sine, with the model packed in one array.

    One call from the integrator with three arguments (numba's dispatch cost grows with
    the number of array arguments). ``data = [amplitudes (6), w, t_r, n_links, n_pre,
    kinds (n_links), R0 (9), m, I (9), free (6), rotated, pins (3 n), u_body (3 n),
    params (18 n), pre (n_pre n), h (3), n_r, rotors (ROTOR_ENTRIES n_r)]`` (packed by
    ``NonlinearModel.ramped_rhs``). The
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
    o += npre * nl
    h = data[o:o + 3]
    nr = int(data[o + 3])
    rotors = data[o + 4:o + 4 + ROTOR_ENTRIES * nr].reshape((nr, ROTOR_ENTRIES))
    if t < tr and tr > 0.0:
        scale = math.sin(math.pi * t / (2.0 * tr)) ** 2 * math.sin(w * t)
    else:
        scale = math.sin(w * t)
    wrench = np.empty(6)
    for i in range(6):
        wrench[i] = data[i] * scale
    out = np.empty(12 + 12 * nr)
    if not ideal_rhs(y, wrench, out, pins, u_body, R0, rotated, mass_p, inertia, kinds,
                     params, pre, free, h, rotors):
        out[:] = np.nan
    return out
