"""The time-domain forms of a coupled system (:class:`hexlin.engines.coupled.CoupledSystem`).

The first-order realisation ``x' = A x + B u``, ``y = C x + D u`` of the isolator on its
structure (interface at G: the isolator's state space with base-acceleration inputs
closed through the structure's equations; per joint: one second-order system in the
isolator's and the structure's coordinates), and the descriptor pencil ``(E, A)`` where a
residual flexibility's massless attachment coordinates make the mass singular.
"""

from __future__ import annotations

import functools

import numpy as np

from ..errors import ModelError
from .linalg import balance


class _Realisation:
    """The realisation's part of :class:`~hexlin.engines.coupled.CoupledSystem` (a mixin:
    it reads the system's isolator, structure matrices, interface map and output rows)."""

    @functools.cached_property
    def _realisation(self):
        """First-order form ``(A, B, C, D, state names)`` of the coupled system."""
        if self.residual_rank:
            raise ModelError("structure.residual: a modal structure with residual flexibility "
                             "has no regular state space (its attachment coordinates are "
                             "massless: a descriptor system); transfer_matrix is exact, and "
                             "poles and natural frequencies come from the descriptor pencil")
        return self._first_order()

    @functools.cached_property
    def _pencil(self):
        """``(E, A)`` of the coupled descriptor system (a structure with a residual)."""
        return self._first_order(pencil=True)

    def _first_order(self, pencil: bool = False):
        """First-order form ``x' = A x + B u``, ``y = C x + D u`` of the coupled system
        (``pencil``: the descriptor pencil ``(E, A)`` instead, for massless coordinates).

        The isolator's state space with base-acceleration inputs has states
        ``[q, q', z, z']``; here ``z = Tz x``, ``z' = Tz x'`` and the base acceleration is
        ``Tz x''``, solved together with the structure's equations (the base wrench's
        feedthrough from base acceleration adds to the structure's mass).
        """
        if self.structure.kind == "frf":
            raise ModelError("structure.kind: an frf structure has no state space (poles, "
                             "natural frequencies, time domain); give matrices or modal data")
        if self.per_joint:
            return self._joint_realisation(pencil)
        model, T = self.model, self.Tz
        iso = model.state_space(inputs=["payload_wrench", "base_acceleration"],
                                outputs=["payload_motion", "base_wrench"])
        A, B, C, D = (np.asarray(x, float) for x in (iso.A, iso.B, iso.C, iso.D))
        ni = A.shape[0] - 12
        n = self._M.shape[0]
        S = self._S
        no = S.shape[0]
        Ax, Az, Av = A[:ni, :ni], A[:ni, ni:ni + 6], A[:ni, ni + 6:]
        Bw, Ba = B[:ni, :6], B[:ni, 6:]
        Cp, Cb = C[:6], C[6:]
        Dp, Db = D[:6], D[6:]
        # base wrench = Cb [xi, T x, T x'] + Db_w w + Db_a T x''
        Meff = self._M - T.T @ Db[:, 6:] @ T
        rhs = np.hstack([T.T @ Cb[:, :ni],
                         -self._K + T.T @ Cb[:, ni:ni + 6] @ T,
                         -self._C + T.T @ Cb[:, ni + 6:] @ T,
                         T.T @ Db[:, :6], S.T])
        if pencil:
            return self._descriptor(iso, ni, n, Meff, rhs)
        G = np.linalg.solve(Meff, rhs)
        Gxi, Gx, Gv, Gw, Gf = np.split(G, np.cumsum([ni, n, n, 6]), axis=1)
        N = ni + 2 * n
        Ac = np.zeros((N, N))
        BaT = Ba @ T
        Ac[:ni] = np.hstack([Ax + BaT @ Gxi, Az @ T + BaT @ Gx, Av @ T + BaT @ Gv])
        Ac[ni:ni + n, ni + n:] = np.eye(n)
        Ac[ni + n:] = np.hstack([Gxi, Gx, Gv])
        Bc = np.zeros((N, 6 + no))
        Bc[:ni] = np.hstack([Bw + BaT @ Gw, BaT @ Gf])
        Bc[ni + n:] = np.hstack([Gw, Gf])
        acc_x = np.hstack([Gxi, Gx, Gv]), np.hstack([Gw, Gf])  # x'' = . state + . input

        def isolator_output(Crow, Drow):
            c = np.hstack([Crow[:, :ni], Crow[:, ni:ni + 6] @ T, Crow[:, ni + 6:] @ T])
            d = np.hstack([Drow[:, :6], np.zeros((Drow.shape[0], no))])
            a = Drow[:, 6:] @ T
            return c + a @ acc_x[0], d + a @ acc_x[1]
        cp, dp = isolator_output(Cp, Dp)
        cb, db = isolator_output(Cb, Db)
        # payload acceleration: the payload motion differentiated twice through the state
        # (its relative degree is two: no feedthrough, and C B = 0)
        cpa, dpa = cp @ Ac @ Ac, cp @ Ac @ Bc
        Cx = np.hstack([np.zeros((no, ni)), S, np.zeros((no, n))])
        Cx_acc = S @ acc_x[0]
        Cc = np.vstack([cp, cpa, cb, Cx, Cx_acc])
        Dc = np.vstack([dp, dpa, db, np.zeros((no, 6 + no)), S @ acc_x[1]])
        states = list(iso.state_labels[:ni]) + [f"structure_q{i}" for i in range(n)] + \
            [f"structure_q{i}_dot" for i in range(n)]
        return Ac, Bc, Cc, Dc, states

    def _descriptor(self, iso, ni, n, Meff, rhs):
        """The interface-at-G coupling with massless attachment coordinates (a residual):
        the pencil ``(E, A)`` of the descriptor system ``E X' = A X + B u`` in
        ``X = [xi, x, x', x'']`` (``x''`` an algebraic variable)."""
        A, B = (np.asarray(x, float) for x in (iso.A, iso.B))
        T = self.Tz
        N = ni + 3 * n
        E = np.eye(N)
        E[ni + 2 * n:, ni + 2 * n:] = 0.0
        Ad = np.zeros((N, N))
        Ad[:ni] = np.hstack([A[:ni, :ni], A[:ni, ni:ni + 6] @ T, A[:ni, ni + 6:] @ T,
                             B[:ni, 6:] @ T])
        Ad[ni:ni + 2 * n, ni + n:] = np.eye(2 * n)
        Ad[ni + 2 * n:] = np.hstack([rhs[:, :ni + 2 * n], -Meff])
        return E, Ad

    def _joint_realisation(self, pencil: bool = False):
        """The per-joint coupling as one second-order system in ``[q, x]``.

        ``M q'' + C q' + K q + sum_i Zv_i Tv_i x = B w`` and
        ``M_s x'' + C_s x' + K_s x = Tv^T L + S^T f`` with the joint loads
        ``L = W(q) + D(Tv x)`` (:func:`hexlin.engines.ports.joint_maps`); states
        ``[q, x, q', x']``.
        """
        model = self.model
        n, ns = model.n, self._M.shape[0]
        S = self._S
        no = S.shape[0]
        K2, C2, M2 = (a + b for a, b in zip(self._isolator_blocks(), self._structure_blocks()))
        Bu = np.zeros((n + ns, 6 + no))
        Bu[:n, :6] = model.B
        Bu[n:, 6:] = S.T
        if pencil:
            return self._joint_descriptor(K2, C2, M2)
        G = np.linalg.solve(M2, np.hstack([K2, C2, Bu]))
        MK, MC, MB = G[:, :n + ns], G[:, n + ns:2 * (n + ns)], G[:, 2 * (n + ns):]
        N = n + ns
        A = np.block([[np.zeros((N, N)), np.eye(N)], [-MK, -MC]])
        B = np.vstack([np.zeros((N, 6 + no)), MB])

        def rows(Pq, Pv, Pa, Du=None):
            """Outputs Pq pos + Pv vel + Pa acc (+ Du u) as state-space rows."""
            c = np.hstack([Pq - Pa @ MK, Pv - Pa @ MC])
            d = Pa @ MB + (0 if Du is None else Du)
            return c, d
        blocks = [rows(*b) for b in self._joint_output_blocks(ns, no)]
        Cc = np.vstack([b[0] for b in blocks])
        Dc = np.vstack([b[1] for b in blocks])
        names = list(model.coordinates) + [f"structure_q{i}" for i in range(ns)]
        return A, B, Cc, Dc, names + [f"{c}_dot" for c in names]

    def _isolator_blocks(self):
        """The isolator's ``K, C, M`` in the coupled coordinates ``[q, x]``: its own
        matrices, its coupling to the base motion ``z = Tz x`` (per joint ``v = Tz x``)
        and the base wrench's terms in that motion, as loads on the structure.

        At G the base wrench rows are taken in their symmetric (Lagrangian) form: an
        engine may write them plus ``X`` times the isolator's own equations (the compliant
        engine's constraint forces do), the same on every motion (``X B = 0``), but not an
        energy; ``X = -(Wq + Kz^T) K^-1`` takes that part out."""
        model, T = self.model, self.Tz
        if self.per_joint:
            mp, n, nl = self._maps, model.n, model.n_links
            Wl, Dl = self._joint_loads()
            Zv = [mp[key].reshape(n, 6 * nl) for key in ("Kv", "Cv", "Mv")]
            return tuple(np.block([[own, Zv[k] @ T], [-T.T @ Wl[k], -T.T @ Dl[k] @ T]])
                         for k, own in enumerate((model.K, model.C, model.M)))
        P = model.plant
        Wq, Wv, Wa, Z0, Z1, Z2, _ = model._groups["base_wrench"]
        X = -np.linalg.solve(model.K.T, (Wq + P.Kz.T).T).T
        return tuple(np.block([[own, Bz @ T], [-T.T @ (W + X @ own), -T.T @ (Z + X @ Bz) @ T]])
                     for own, Bz, W, Z in ((model.K, P.Kz, Wq, Z0), (model.C, P.Cz, Wv, Z1),
                                           (model.M, P.Mz, Wa, Z2)))

    def _structure_blocks(self):
        """The structure's ``K, C, M`` (attachment coordinates included) in ``[q, x]``."""
        n = self.model.n
        return tuple(np.block([[np.zeros((n, n)), np.zeros((n, len(X)))],
                               [np.zeros((len(X), n)), X]])
                     for X in (self._K, self._C, self._M))

    def _joint_loads(self):
        """The joint loads ``L`` from ``q, q', q''`` (``Wl``) and from the joint motions
        ``v, v', v''`` (``Dl``, block diagonal), three matrices each."""
        mp, n, nl = self._maps, self.model.n, self.model.n_links
        Wl = [W.reshape(6 * nl, n) for W in mp["W"]]
        Dl = [np.zeros((6 * nl, 6 * nl)) for _ in range(3)]
        for k in range(3):
            for i in range(nl):
                Dl[k][6 * i:6 * i + 6, 6 * i:6 * i + 6] = mp["D"][k][i]
        return Wl, Dl

    def _joint_output_blocks(self, ns, no) -> list:
        """Per output group ``(Pq, Pv, Pa)``: the outputs from the positions, velocities
        and accelerations of ``[q, x]``."""
        mp, T, S = self._maps, self.Tz, self._S
        n = self.model.n
        Wl, Dl = self._joint_loads()
        zero = np.zeros
        Sp = np.hstack([mp["S"], zero((6, ns))])
        Sx = np.hstack([zero((no, n)), S])
        Ploads = [np.hstack([Wl[k], Dl[k] @ T]) for k in range(3)]
        return [(Sp, zero(Sp.shape), zero(Sp.shape)),
                (zero(Sp.shape), zero(Sp.shape), Sp),
                tuple(self.Wsum @ P for P in Ploads),
                (Sx, zero(Sx.shape), zero(Sx.shape)),
                (zero(Sx.shape), zero(Sx.shape), Sx)]

    def _condensed_joint_state_space(self):
        """The per-joint coupling with a residual as a regular state space ``(A, B, C, D)``
        (balanced), its massless, undamped directions condensed out exactly; None where
        they are not (a massless direction with damping, or a singular remainder).

        The directions ``N_r`` with ``M2 N_r = C2 N_r = 0`` (and ``N_l`` on the left, as
        many) carry only stiffness, so ``y_n = K_nn^-1 (N_l^T B u - K_nr y)`` holds at
        every frequency, ``K_nn = N_l^T K2 N_r``, ``K_nr = N_l^T K2 Q_r``: what is left,
        ``M_e y'' + C_e y' + K_e y = B_e u``, has a regular mass (the struts' base mass
        seen through the residual's attachment coordinates makes some of it light, not
        zero) and the finite poles of the descriptor pencil. ``y`` are the coordinates
        but as many as there are such directions (``Q_r``, ``P_r`` the identity's other
        columns; those taken out by a pivoted QR of ``N_r^T``, ``N_l^T``): the light
        directions stay where they were, so that balancing the state space still scales
        them (an orthonormal complement mixes every coordinate's scale: 1.7e-9 against
        the solve on the example panel, this 2.8e-10). The state space has a true
        feedthrough ``D``, so the modal form's second sum (exact at high frequency,
        :meth:`_ModalForm._modal_H`) exists: the descriptor pencil's partial fractions
        lost 1e-8 to 2e-7 of the base wrench at 1 kHz on the example panel's default
        modal file (43 modes with the residual). The outputs' ``s`` and ``s^2`` terms in
        ``u`` through ``y_n`` (a massless spring's velocity or acceleration) are left
        out: the entries that have them are improper, fail the probes and are solved."""
        import scipy.linalg

        K2, C2, M2 = (a + b for a, b in zip(self._isolator_blocks(), self._structure_blocks()))
        B, blocks = self._joint_descriptor_io()
        N = len(K2)
        Bu = B[2 * N:]
        Pq, Pv, Pa = (np.vstack([b[0][:, k * N:(k + 1) * N] for b in blocks]) for k in range(3))

        def null(X):
            """An orthonormal basis of the null space of the rows of X."""
            _, sigma, Vt = np.linalg.svd(X)
            rank = int(np.sum(sigma > 1e-12 * max(sigma.max(initial=0.0), 1e-300)))
            return Vt[rank:].T

        Nr, Nl = null(np.vstack([M2, C2])), null(np.hstack([M2, C2]).T)
        d = Nr.shape[1]
        if d != Nl.shape[1] or not d:
            return None

        def kept(basis):
            """The coordinates left when ``d`` are taken out along ``basis``."""
            pivots = scipy.linalg.qr(basis.T, pivoting=True, mode="r")[1]
            return np.setdiff1d(np.arange(N), pivots[:d])
        ck, rk = kept(Nr), kept(Nl)
        try:
            X = np.linalg.solve(Nl.T @ K2 @ Nr, np.hstack([Nl.T @ K2[:, ck], Nl.T @ Bu]))
        except np.linalg.LinAlgError:
            return None
        m = len(ck)
        F, G = X[:, :m], X[:, m:]
        Krn = K2[rk] @ Nr
        Ke, Ce, Me = K2[np.ix_(rk, ck)] - Krn @ F, C2[np.ix_(rk, ck)], M2[np.ix_(rk, ck)]
        Be = Bu[rk] - Krn @ G
        sigma = np.linalg.svd(Me, compute_uv=False)
        if sigma.min() <= 1e-12 * sigma.max():
            return None  # a massless but damped direction: first order, no regular mass
        X = np.linalg.solve(Me, np.hstack([Ke, Ce, Be]))
        MK, MC, MB = X[:, :m], X[:, m:2 * m], X[:, 2 * m:]
        A = np.block([[np.zeros((m, m)), np.eye(m)], [-MK, -MC]])
        Bs = np.vstack([np.zeros((m, Bu.shape[1])), MB])
        Y = -Nr @ F  # [q, x] from y
        Y[ck, np.arange(m)] += 1.0
        Cq, Cv, Ca = Pq @ Y, Pv @ Y, Pa @ Y
        C = np.hstack([Cq - Ca @ MK, Cv - Ca @ MC])
        D = Ca @ MB + Pq @ Nr @ G
        return (*balance(A, Bs, C), D)

    def _joint_descriptor(self, K2, C2, M2):
        """The per-joint coupling with massless attachment coordinates (a residual): the
        pencil ``(E, A)`` of the descriptor system in ``[x, x', x'']`` (``x = [q, x_s]``,
        ``x''`` algebraic)."""
        N = len(K2)
        E = np.eye(3 * N)
        E[2 * N:, 2 * N:] = 0.0
        A = np.zeros((3 * N, 3 * N))
        A[:2 * N, N:] = np.eye(2 * N)
        A[2 * N:] = np.hstack([-K2, -C2, -M2])
        return E, A

    def _joint_descriptor_io(self):
        """``B`` and the output blocks ``(C, D)`` of :meth:`_joint_descriptor`."""
        n, ns = self.model.n, self._M.shape[0]
        no = self._S.shape[0]
        Bu = np.zeros((n + ns, 6 + no))
        Bu[:n, :6] = self.model.B
        Bu[n:, 6:] = self._S.T
        N = n + ns
        B = np.vstack([np.zeros((2 * N, 6 + no)), Bu])
        blocks = [(np.hstack(P), np.zeros((len(P[0]), 6 + no)))
                  for P in self._joint_output_blocks(ns, no)]
        return B, blocks

    def _descriptor_io(self):
        """``B`` and the output blocks ``(C, D)`` of :meth:`_descriptor` (interface at G)."""
        T, S = self.Tz, self._S
        iso = self.model.state_space(inputs=["payload_wrench", "base_acceleration"],
                                     outputs=["payload_motion", "base_wrench"])
        Ai, Bi, Ci, Di = (np.asarray(x, float) for x in (iso.A, iso.B, iso.C, iso.D))
        ni, n, no = Ai.shape[0] - 12, self._M.shape[0], S.shape[0]
        B = np.zeros((ni + 3 * n, 6 + no))
        B[:ni, :6] = Bi[:ni, :6]
        B[ni + 2 * n:, :6] = T.T @ Di[6:, :6]
        B[ni + 2 * n:, 6:] = S.T

        def isolator(Crow, Drow):
            c = np.hstack([Crow[:, :ni], Crow[:, ni:ni + 6] @ T, Crow[:, ni + 6:] @ T,
                           Drow[:, 6:] @ T])
            return c, np.hstack([Drow[:, :6], np.zeros((len(Drow), no))])

        zero = np.zeros((no, n))
        motion, wrench = isolator(Ci[:6], Di[:6]), isolator(Ci[6:], Di[6:])
        # payload acceleration has no row here (refused in descriptor): NaN placeholders
        blank = (np.full_like(motion[0], np.nan), np.full_like(motion[1], np.nan))
        none = np.zeros((no, 6 + no))
        return B, [motion, blank, wrench,
                   (np.hstack([np.zeros((no, ni)), S, zero, zero]), none),
                   (np.hstack([np.zeros((no, ni)), zero, zero, S]), none)]

    def _finite_poles(self) -> np.ndarray:
        """The finite generalised eigenvalues of the descriptor pencil.

        Both descriptor forms (:meth:`_descriptor`, :meth:`_joint_descriptor`) are
        ``E = diag(I, 0)`` with the accelerations ``x''`` as the algebraic variables, whose
        rows are ``[..., -C, -M]`` in ``[..., x', x'']``. How many eigenvalues are finite
        follows from the structure, not from their size: each direction ``N`` in which
        the mass vanishes (a massless attachment coordinate) takes away the two
        eigenvalues of a second-order coordinate and gives one back where it is damped,
        ``rank(E) - 2 dim N + rank(N^T C N)``; the finite ones are then that many of the
        smallest. (An infinite eigenvalue of a higher-index block comes out of QZ at
        ``eps^(-1/k)`` of the scale, anywhere from 1e8 to 1e15 rad/s here, so no
        threshold on the size separates them reliably: a one-ulp change of the model
        moved three of them below the old one.)
        """
        import scipy.linalg

        E, A = self._pencil
        count = self._finite_count()
        # balanced first (a diagonal similarity of both, as the modal form): unbalanced,
        # the kHz attachment poles set QZ's scale and the isolator's poles came out 1e-8
        # to 1e-5 off, moving with the BLAS threads and the model's last bits
        _, (scale, _) = scipy.linalg.matrix_balance(np.abs(A) + np.abs(E), permute=False,
                                                    separate=True)
        A, E = (X / scale[:, None] * scale[None, :] for X in (A, E))
        alpha, beta = scipy.linalg.eigvals(A, E, homogeneous_eigvals=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(beta != 0, alpha / np.where(beta != 0, beta, 1.0), np.inf)
        return lam[np.argsort(np.abs(lam), kind="stable")[:count]]

    def _finite_count(self) -> int:
        """How many eigenvalues of the descriptor pencil are finite (see
        :meth:`_finite_poles`)."""
        E, A = self._pencil
        algebraic = np.flatnonzero(~E.any(axis=1))
        n = len(algebraic)
        first = len(E) - n
        M = -A[first:, first:]
        C = -A[first:, first - n:first]
        _, sigma, Vt = np.linalg.svd(M)
        null = Vt[sigma <= 1e-12 * max(sigma.max(initial=0.0), 1e-300)].T
        damped = 0
        if null.shape[1]:
            CN = null.T @ C @ null
            damped = int(np.linalg.matrix_rank(CN, tol=1e-12 * max(np.abs(C).max(), 1e-300)))
        return first - 2 * null.shape[1] + damped

    def _quadratic_modes(self, K, C, M):
        """Oscillatory eigenpairs ``(lambda, phi)`` of ``lambda^2 M + lambda C + K``, the
        rigid-body ones left out as in :meth:`_oscillatory`; ``phi`` over ``[q, x]``."""
        import scipy.linalg

        N = len(K)
        if self.residual_rank:  # massless attachment coordinates: a singular M
            E = scipy.linalg.block_diag(np.eye(N), M)
            A = np.block([[np.zeros((N, N)), np.eye(N)], [-K, -C]])
            (alpha, beta), V = scipy.linalg.eig(A, E, homogeneous_eigvals=True)
            limit = np.linalg.norm(A, 1) / np.linalg.norm(E, 1) / np.sqrt(np.finfo(float).eps)
            finite = np.abs(alpha) < np.abs(beta) * limit
            lam, V = alpha[finite] / beta[finite], V[:, finite]
        else:
            G = np.linalg.solve(M, np.hstack([K, C]))
            A = np.block([[np.zeros((N, N)), np.eye(N)], [-G[:, :N], -G[:, N:]]])
            lam, V = np.linalg.eig(A)
        order = np.argsort(np.abs(lam), kind="stable")[2 * self.structure.rigid_body_modes:]
        order = order[lam[order].imag > 0]
        return lam[order], V[:N, order]

    def descriptor(self, inputs="payload_wrench", outputs="structure_acceleration") -> dict:
        """The coupled system as a descriptor system ``E X' = A X + B u``, ``y = C X + D u``.

        Defined for every structure with matrices or modes, with or without residual
        flexibility; it is what exists where :meth:`state_space` is refused (a residual's
        massless attachment coordinates make ``E`` singular). The accelerations are
        states with an algebraic row each: ``X = [xi, x, x', x'']`` at G (``xi`` the
        isolator's states), ``X = [x, x', x'']`` with ``x = [q, x_s]`` per joint.
        ``C (s E - A)^-1 B + D`` is :meth:`transfer_matrix` (a test checks it).

        Parameters
        ----------
        inputs, outputs : str or sequence of str
            Groups or single signals (see the class docstring); at G
            ``payload_acceleration`` is refused (in this form it is the payload motion
            differentiated twice, not an output row).

        Returns
        -------
        dict
            ``E, A, B, C, D`` (ndarrays) and ``inputs``, ``outputs`` (signal names).
        """
        ins, outs = self._select(inputs, "input"), self._select(outputs, "output")
        E, A = self._pencil
        if self.per_joint:
            B, blocks = self._joint_descriptor_io()
        else:
            B, blocks = self._descriptor_io()
        rows, cols = self._rows(), self._columns()
        C = np.vstack([b[0] for b in blocks])
        D = np.vstack([b[1] for b in blocks])
        if not self.per_joint and any(g == "payload_acceleration" for g, _, _ in outs):
            raise ModelError("outputs: payload_acceleration has no row in the descriptor form "
                             "of an interface at G; take payload_motion (times -omega^2)")
        r = [rows[g] + k for g, k, _ in outs]
        c = [cols[g] + k for g, k, _ in ins]
        return {"E": E, "A": A, "B": B[:, c], "C": C[r], "D": D[np.ix_(r, c)],
                "inputs": [x[2] for x in ins], "outputs": [x[2] for x in outs]}
