"""The modal form of a coupled system (:class:`hexlin.engines.coupled.CoupledSystem`).

The partial fractions of the coupled state space, or of its descriptor pencil with a
residual flexibility: one eigendecomposition, cached, then every grid is a sum over the
poles with the fast poles folded into a power series (:meth:`_ModalForm._modal_H`). Whether
the form is accurate enough on a grid is measured against the exact solve at a few probe
frequencies (:meth:`_ModalForm._modal_accurate`), not guessed from a condition estimate.
"""

from __future__ import annotations

import functools

import numpy as np

from ..errors import ModelError
from .linalg import modal_solve
from .ports import joint_ports

#: The modal form is taken on a grid when it agrees with the exact solve to this at its
#: probe frequencies (each entry against the largest of its output row there).
MODAL_ACCURACY_RTOL = 1e-8
#: Frequencies of a grid at which the modal form is checked against the solve.
MODAL_PROBES = 7
#: A pole above this multiple of a block's highest frequency enters the modal form as
#: the power series of its term (see :meth:`_ModalForm._modal_H`).
FAST_POLE_RATIO = 4.0
#: Terms of that series: ``(1 / FAST_POLE_RATIO)^(terms + 1) / (1 - 1 / ratio)`` < 1e-12.
FAST_POLE_TERMS = 20
#: Work of one block of the modal form at most: its frequencies times the poles it sums
#: exactly (those not in its series, plus :data:`FAST_POLE_TERMS`). On a sorted grid the
#: blocks are short where many poles are near and long where few are (most of a
#: thousand-mode structure's poles lie above a low block, in its series): the cost follows
#: the poles near each frequency, with few blocks (each costs about thirty array
#: operations whatever its size).
MODAL_BLOCK_WORK = 16_000
#: ``i^m``, m = 1 ... :data:`FAST_POLE_TERMS`: ``s^m = i^m omega^m`` on the imaginary axis.
_PHASES = np.array([1j, -1.0, -1j, 1.0] * (FAST_POLE_TERMS // 4 + 1))[:FAST_POLE_TERMS]


class _ModalForm:
    """The modal form's part of :class:`~hexlin.engines.coupled.CoupledSystem` (a mixin:
    it reads the system's realisation, pencil, rows and exact solve)."""

    def _modal_terms(self, pick_r, pick_c) -> dict:
        """What :meth:`_modal_H` needs of the picked entries, once per selection (an
        acceleration row's residues are its motion row's): the poles from the fastest
        down with their residues ``(poles, out x in)`` (a block takes its slow poles as
        a slice); the sums over the fastest poles that the series takes and their
        round-off bounds (a block picks them instead of forming them); the sizes the
        bounds of the slow poles sum; the picked static part, feedthrough and
        acceleration rows."""
        lam, CV, W, H0, twice, D = self._modal
        r = np.array([twice.get(i, i) for i in pick_r], int)
        order = np.argsort(-np.abs(lam), kind="stable")
        res = (CV[r].T[:, :, None] * W[:, None, pick_c]).reshape(len(lam), -1)[order]
        size, speeds, inverse = np.abs(res), np.abs(lam[order]), 1.0 / lam[order]
        powers = np.cumprod(np.broadcast_to(inverse, (FAST_POLE_TERMS, len(lam))), axis=0)
        # sums[j, m]: the fastest j poles' sum of r_k / lambda_k^m (m = 0: r_k)
        parts = np.concatenate([res[None], powers[:, :, None] * res[None]], axis=0)
        sums = np.zeros((len(lam) + 1, FAST_POLE_TERMS + 1, res.shape[1]), complex)
        np.cumsum(parts.transpose(1, 0, 2), axis=0, out=sums[1:])
        bounds = np.zeros((len(lam) + 1, 2, res.shape[1]))
        np.cumsum(np.stack([size, size * np.abs(inverse)[:, None]], axis=1), axis=0,
                  out=bounds[1:])
        return {"poles": lam[order], "residues": res, "speeds": speeds,
                "minus_speeds": -speeds, "sums": sums, "bounds": bounds,
                "bound_sizes": np.hstack([size, speeds[:, None] * size]),
                "static": H0[np.ix_(r, pick_c)].ravel(),
                "feedthrough": None if D is None else D[np.ix_(r, pick_c)].ravel(),
                "moved": np.array([i in twice for i in pick_r], bool)}

    def _modal_H(self, s, pick_r, pick_c, terms=None, dual=True) -> np.ndarray:
        """The modal form's H on ``s`` (rad/s, on the imaginary axis: ``i omega``) for the
        picked rows and columns.

        Two sums of the same partial fractions, ``H(s) = H(0) + sum_k r_k s / (lambda_k (s
        - lambda_k))`` (the static part exact, mode acceleration: nothing lost to
        cancellation below the poles) and ``H(s) = D + sum_k r_k / (s - lambda_k)`` (the
        feedthrough exact: nothing lost where an output rolls off steeply above the
        isolator's poles, the payload motion at 1 kHz); each entry at each frequency
        takes the one whose round-off bound ``sum_k |term_k|`` is smaller (``dual``;
        else the first alone, half the work, where the probes find it accurate). A
        descriptor form has no exact feedthrough (its infinite eigenvalues) and takes
        the first.
        Acceleration rows (``twice``) are ``s^2`` times their motion rows.

        Poles above :data:`FAST_POLE_RATIO` times the block's highest ``|s|`` enter as
        the power series of their terms in ``s / lambda_k`` (:data:`FAST_POLE_TERMS`
        terms, truncated below 1e-12 of each term): one polynomial for all of them, so
        the cost follows the poles near the block, not all of a thousand-mode
        structure's."""
        if terms is None:
            terms = self._modal_terms(pick_r, pick_c)
        shape = (len(s), len(pick_r), len(pick_c))
        n_fast = int(np.searchsorted(terms["minus_speeds"], -FAST_POLE_RATIO * np.abs(s).max(),
                                     side="left"))
        lam = terms["poles"][n_fast:]
        residues = terms["residues"][n_fast:]
        sums, bounds = terms["sums"][n_fast], terms["bounds"][n_fast]
        gap = s[:, None] - lam
        g = s[:, None] / gap  # s / (s - lambda): r_k / lambda_k are the residues here
        dual = dual and terms["feedthrough"] is not None
        H = g @ residues
        if dual:  # both bounds from |1 / (s - lambda_k)|: |s| and |lambda_k| times it
            both = (1.0 / np.abs(gap)) @ terms["bound_sizes"][n_fast:]
            bound_static = np.abs(s)[:, None] * both[:, :residues.shape[1]]
            bound_feed = both[:, residues.shape[1]:]
        if n_fast:  # s^m of the series: i^m omega^m (exact, as the products of s)
            omega = np.cumprod(np.broadcast_to(s.imag, (FAST_POLE_TERMS, len(s))), axis=0)
            series = (omega.T * _PHASES) @ sums[1:]
            H -= series
            if dual:
                bound_static += np.abs(s)[:, None] * bounds[1][None, :]
        H += terms["static"]
        if dual:
            other = (lam / gap) @ residues  # r_k / (s - lambda_k) with these residues
            if n_fast:
                other -= sums[0][None, :] + series
                bound_feed += bounds[0][None, :]
            other += terms["feedthrough"]
            H = np.where(bound_feed < bound_static, other, H)
        H = H.reshape(shape)
        moved = terms["moved"]
        if moved.any():
            H[:, moved] *= (s ** 2)[:, None, None]
        return H

    def _modal_blocks(self, f, terms, most) -> list:
        """Slices of the grid ``f`` (Hz) for :meth:`_modal_H`: each as long as its work
        (frequencies times the poles it sums exactly, those below
        :data:`FAST_POLE_RATIO` times its highest frequency, plus the series' terms)
        stays within :data:`MODAL_BLOCK_WORK`, and at most ``most`` frequencies (the
        memory bound); at least one frequency."""
        n_f, blocks, start = len(f), [], 0
        omega = 2 * np.pi * np.abs(f)
        while start < n_f:
            top = np.maximum.accumulate(omega[start:start + most])
            n_fast = np.searchsorted(terms["minus_speeds"], -FAST_POLE_RATIO * top,
                                     side="left")
            work = np.arange(1, len(top) + 1) * (len(terms["speeds"]) - n_fast
                                                 + FAST_POLE_TERMS)
            size = max(1, int(np.searchsorted(work, MODAL_BLOCK_WORK, side="right")))
            blocks.append(slice(start, start + size))
            start += size
        return blocks

    def _modal_accurate(self, f, pick_r, pick_c):
        """Whether the modal form gives the picked entries of H on the grid ``f`` to
        :data:`MODAL_ACCURACY_RTOL`: False (its first sum alone is, to a tenth of it),
        True (both sums
        are needed, see :meth:`_modal_H`) or None (it is not); measured against the exact
        solve
        (:meth:`_evaluate`) at :data:`MODAL_PROBES` frequencies of the grid (its ends
        among them: a polynomial part the partial fractions miss, or a fast pole's
        cancellation, is largest at the top; slow poles' round-off at the bottom).

        Each entry's error is taken against the largest entry of its output row at that
        frequency (the outputs differ in units). The solve at a probe is cached by
        frequency, so repeated calls on one grid pay it once."""
        probes = np.unique(f[np.linspace(0, len(f) - 1, MODAL_PROBES).round().astype(int)])
        key = (probes.tobytes(), tuple(pick_r), tuple(pick_c))
        if key in self._verdicts:
            self.modal_error, verdict = self._verdicts[key]
            return verdict
        verdict = self._measure(probes, pick_r, pick_c)
        if len(self._verdicts) > 64:
            self._verdicts.clear()
        self._verdicts[key] = (self.modal_error, verdict)
        return verdict

    def _measure(self, probes, pick_r, pick_c):
        """The verdict of :meth:`_modal_accurate` at ``probes`` (Hz)."""
        cache = self._probe_cache
        new = [x for x in probes if x not in cache]
        if new:
            s = 2j * np.pi * np.array(new)
            exact = self._evaluate(s)
            everything = list(range(exact.shape[1]))
            columns = list(range(exact.shape[2]))
            single = self._modal_H(s, everything, columns, dual=False)
            both = self._modal_H(s, everything, columns)
            for k, x in enumerate(new):
                cache[x] = (np.abs(single[k] - exact[k]), np.abs(both[k] - exact[k]),
                            np.abs(exact[k]))
        worst = [0.0, 0.0]
        for x in probes:
            *diffs, size = (a[np.ix_(pick_r, pick_c)] for a in cache[x])
            scale = size.max(axis=1, keepdims=True)
            for i, diff in enumerate(diffs):
                with np.errstate(divide="ignore", invalid="ignore"):
                    err = np.where(scale > 0, diff / scale, np.where(diff > 0, np.inf, 0.0))
                worst[i] = max(worst[i], float(err.max(initial=0.0)))
        if worst[0] <= MODAL_ACCURACY_RTOL / 10:  # margin: between the probes it may be 2x
            self.modal_error = worst[0]
            return False
        self.modal_error = worst[1]
        return True if worst[1] <= MODAL_ACCURACY_RTOL else None

    @functools.cached_property
    def _probe_cache(self) -> dict:
        return {}

    @functools.cached_property
    def _terms_cache(self) -> dict:
        return {}

    @functools.cached_property
    def _verdicts(self) -> dict:
        return {}

    @functools.cached_property
    def _modal(self):
        """``(poles, C V, Lambda^-1 V^-1 B, H(0), twice, D)`` of the coupled system, or
        None (rigid-body or defective poles); ``D`` the feedthrough (None for a descriptor
        system).

        ``twice`` maps an acceleration row to its motion row where the form gives the
        acceleration as ``s^2`` times the motion (a descriptor system, see
        :meth:`_modal_H`); empty for a regular state space. Whether the form is accurate
        enough on a grid is measured there (:meth:`_modal_accurate`), not guessed from a
        condition estimate: a modal structure's stiff, light interface rows make ``V``
        look ill-conditioned in the 1-norm (1/rcond 4e6 at 400 modes) while the partial
        fractions agree with the solve to 1e-10."""
        if self.structure.rigid_body_modes:
            return None  # double poles at zero: defective, and no static part
        if self.residual_rank:
            return self._descriptor_modal()
        return self._state_space_form(*self._realisation[:4])

    def _state_space_form(self, A, B, C, D):
        """The modal form of a regular state space ``(A, B, C, D)`` (see :attr:`_modal`),
        or None (a pole at zero, or no eigenvector solve)."""
        lam, V = np.linalg.eig(A)
        if np.abs(lam).min() == 0:
            return None
        W = modal_solve(V, B.astype(complex))
        if W is None:  # equilibrated, no condition limit: the probes judge it
            W = modal_solve(V, B.astype(complex), checked=False)
        if W is None:
            return None
        try:
            static = D - C @ np.linalg.solve(A, B)
        except np.linalg.LinAlgError:
            return None
        return lam, C @ V, W / lam[:, None], static, self._accelerations(), D

    def _accelerations(self) -> dict:
        """Each acceleration row -> its motion row: the modal form gives an acceleration
        as ``s^2`` times the motion, whose static part is exact (the partial fractions of
        the acceleration itself lose its ``s^2`` rise at low frequency to round-off of
        the residues, 1e-7 at 0.1 Hz on a 400-mode panel; and a residual's massless
        springs make it improper)."""
        rows = self._rows()
        no = self._S.shape[0]
        twice = {rows["payload_acceleration"] + k: rows["payload_motion"] + k for k in range(6)}
        twice.update({rows["structure_acceleration"] + k: rows["structure_motion"] + k
                      for k in range(no)})
        return twice

    def _descriptor_modal(self):
        """The modal form of the descriptor system of a structure with a residual.

        Per joint, first that of the regular state space with the residual's massless,
        undamped directions condensed out exactly
        (:meth:`~hexlin.engines.coupled_pencil._Realisation._condensed_joint_state_space`):
        it has a feedthrough, so both sums of :meth:`_modal_H` exist, and it is two to
        three decades more accurate than the pencil's partial fractions (which lose up to
        2e-7 of the base wrench at 1 kHz on the example panel's default modal file). Else
        (interface at G, or a massless direction with damping) the pencil's:

        The finite eigenvalues of the pencil ``(E, A)`` (:meth:`_finite_count` of them)
        with their right and left eigenvectors ``v_k``, ``w_k`` give
        ``(s E - A)^-1 = sum_k v_k w_k^H / (w_k^H E v_k (s - lambda_k))`` plus a
        polynomial part from the infinite eigenvalues, which is constant where the
        outputs are proper (index one): then ``H(s) = H(0) + sum_k r_k s / (lambda_k (s -
        lambda_k))`` exactly, ``H(0) = D - C A^-1 B``. Accelerations are taken as ``s^2``
        times the motions (a massless spring's acceleration is improper); the entries
        that stay improper (a joint's base wrench per structure force through the
        residual) fail the probes and are solved."""
        import scipy.linalg

        if self.per_joint:
            condensed = self._condensed_joint_state_space()
            form = None if condensed is None else self._state_space_form(*condensed)
            if form is not None:
                return form
        E, A = self._pencil
        B, blocks = self._joint_descriptor_io() if self.per_joint else self._descriptor_io()
        C = np.nan_to_num(np.vstack([b[0] for b in blocks]))  # blank rows never used
        D = np.nan_to_num(np.vstack([b[1] for b in blocks]))
        twice = self._accelerations()
        # balanced (a diagonal similarity of both): unbalanced, the accelerations'
        # algebraic rows leave the left eigenvectors' residues 1e-4 off at 1 kHz
        _, (scale, _) = scipy.linalg.matrix_balance(np.abs(A) + np.abs(E), permute=False,
                                                    separate=True)
        Ab, Eb = (X / scale[:, None] * scale[None, :] for X in (A, E))
        (alpha, beta), VL, VR = scipy.linalg.eig(Ab, Eb, left=True, right=True,
                                                 homogeneous_eigvals=True)
        VL, VR = VL / scale[:, None], VR * scale[:, None]  # of (A, E)
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = np.where(beta != 0, alpha / np.where(beta != 0, beta, 1.0), np.inf)
        order = np.argsort(np.abs(lam), kind="stable")[:self._finite_count()]
        lam, VL, VR = lam[order], VL[:, order], VR[:, order]
        if not np.all(np.isfinite(lam)) or np.abs(lam).min() == 0:
            return None
        norm = np.einsum("ik,ij,jk->k", VL.conj(), E, VR)
        size = np.linalg.norm(E.T @ VL, axis=0) * np.linalg.norm(E @ VR, axis=0)
        if not np.all(np.abs(norm) > 1e-10 * size):
            return None  # a defective finite eigenvalue
        try:
            static = D - C @ np.linalg.solve(A, B)
        except np.linalg.LinAlgError:
            return None
        W = (VL.conj().T @ B) / norm[:, None]
        return lam, C @ VR, W / lam[:, None], static, twice, None

    def _solve_width(self) -> int:
        """Complex numbers a frequency of :meth:`_evaluate` (its largest temporaries)."""
        st = self.structure
        nr = self.Tz.shape[0] + self._S.shape[0]
        if st.kind == "frf":
            return 4 * nr * nr
        if st.kind == "modal":
            return 2 * nr * (st.n + nr)
        N = self._M.shape[0]
        return 2 * N * (N + nr)

    def _evaluate(self, s, iso=None) -> np.ndarray:
        """Every output per every input, shape (n_f, 18 + 2 n_out, 6 + n_out).

        ``iso``, optional: the isolator's ports at each point in place of the model's
        (payload wrench and base motion, or per joint its motion, to payload motion and
        base wrench, or per joint its loads: :func:`joint_ports`), e.g. with a rotor at
        each point's speed."""
        st, T = self.structure, self.Tz
        f = np.abs(s) / (2 * np.pi)
        if iso is not None:
            pass
        elif self.per_joint:
            iso = joint_ports(self.model, f)
        else:
            iso = self.model.transfer_matrix(f, inputs=["payload_wrench", "base_motion"],
                                             outputs=["payload_motion", "base_wrench"]).H
        Hpw, Hpz, Hbw, Hbz = iso[:, :6, :6], iso[:, :6, 6:], iso[:, 6:, :6], iso[:, 6:, 6:]
        S = self._S
        Hs = None
        if st.kind == "frf":
            Hs = st.at(f)
        elif st.kind == "modal":  # never the solve at the modal size
            Hs, T, S = self._row_receptance(s)
        no = S.shape[0]
        ss = s[:, None, None]
        rhs = np.concatenate([T.T @ Hbw, np.broadcast_to(S.T.astype(complex),
                                                         (len(s), *S.T.shape))], axis=2)
        try:
            if Hs is not None:  # substructuring: (I + H_s Z_i) x = H_s rhs
                X = np.linalg.solve(np.eye(Hs.shape[1]) - Hs @ (T.T @ Hbz @ T), Hs @ rhs)
            else:
                Z = ss ** 2 * self._M + ss * self._C + self._K - T.T @ Hbz @ T
                X = np.linalg.solve(Z, rhs)
        except np.linalg.LinAlgError:
            raise ModelError("frequency_hz: the coupled dynamic stiffness is singular at one "
                             "of the frequencies (a pole)") from None
        z = T @ X
        yp = np.concatenate([Hpw, np.zeros((len(s), 6, no))], axis=2) + Hpz @ z
        loads = np.concatenate([Hbw, np.zeros((len(s), Hbw.shape[1], no))], axis=2) + Hbz @ z
        Fb = self.Wsum @ loads
        xs = S @ X
        return np.concatenate([yp, ss ** 2 * yp, Fb, xs, ss ** 2 * xs], axis=1)

    def _row_receptance(self, s):
        """A modal structure as receptance over its rows (the interface or joint rows, then
        the output rows): ``Phi diag(h) Phi^T (+ R)``, ``h = 1 / (s^2 + 2 zeta w s +
        w^2)``, and the maps ``T``, ``S`` picking the rows. The same coupling as the modal
        coordinates (and a residual's attachment coordinates, :meth:`_attach_residual`) on
        the rows only: a batched solve of their size instead of modes plus rank R."""
        st, n = self.structure, self.structure.n
        Phi = np.vstack([self.Tz[:, :n], self._S[:, :n]])
        L = np.vstack([self.Tz[:, n:], self._S[:, n:]])
        h = 1.0 / (s[:, None] ** 2 + s[:, None] * np.diag(st.C) + np.diag(st.K))
        Hs = (Phi * h[:, None, :]) @ Phi.T + L @ L.T
        rows = np.eye(len(Phi))
        return Hs, rows[:self.Tz.shape[0]], rows[self.Tz.shape[0]:]

    def response_with_ports(self, s, ports, inputs=None, outputs=None) -> np.ndarray:
        """H at Laplace points ``s`` with the isolator's ports given at each point.

        The coupling of :meth:`transfer_matrix` (the exact solve) with ``ports`` in place
        of the model's: payload wrench and base motion (per joint its motion) to payload
        motion and base wrench (per joint its loads), as
        :func:`hexlin.engines.ports.joint_ports` and
        :func:`hexlin.budget.at_speed.isolator_ports` give them (e.g. a rotor at each
        point's speed).

        Parameters
        ----------
        s : ndarray, shape (n_p,)
            ``2 pi i f`` (rad/s), f > 0.
        ports : ndarray, shape (n_p, 12, 12) or (n_p, 6 + 6 n_links, 6 + 6 n_links)
            The isolator's ports at each point.
        inputs, outputs : str or sequence of str, optional
            As in :meth:`transfer_matrix`.

        Returns
        -------
        ndarray, shape (n_p, n_out, n_in), complex
        """
        rows, cols = self._rows(), self._columns()
        pick_r = [rows[g] + k for g, k, _ in self._select(outputs, "output")]
        pick_c = [cols[g] + k for g, k, _ in self._select(inputs, "input")]
        return self._evaluate(np.asarray(s), ports)[:, pick_r][:, :, pick_c]

    def high_frequency_limit(self) -> np.ndarray:
        """The exact limit of the default plant's H as f -> infinity.

        The feedthrough ``D`` of the coupled state space; with a residual flexibility
        (a descriptor system) ``H(0) + sum_k r_k / lambda_k`` of its modal form (the
        constant polynomial part of an index-one pencil; acceleration rows ``s^2`` times
        their motions have no finite limit and are refused).

        Returns
        -------
        ndarray, shape (n_out, n_in)

        Raises
        ------
        ModelError
            For an frf structure (measured on a finite grid), without a modal form, or for
            acceleration outputs of a descriptor system.
        """
        if self.structure.kind == "frf":
            raise ModelError("structure.kind: an frf structure has no limit at infinite "
                             "frequency (it is measured on a finite grid)")
        ins, outs = self._select(None, "input"), self._select(None, "output")
        rows, cols = self._rows(), self._columns()
        pick_r = [rows[g] + k for g, k, _ in outs]
        pick_c = [cols[g] + k for g, k, _ in ins]
        if not self.residual_rank:
            return np.asarray(self._plant_matrices(ins, outs)[3], float)
        form = self._modal
        if form is None or any(i in form[4] for i in pick_r):
            raise ModelError("outputs: no finite limit at infinite frequency of this "
                             "descriptor system's default plant (accelerations, or no modal "
                             "form)")
        _, CV, W, H0, _, _ = form
        return H0[np.ix_(pick_r, pick_c)] + (CV[pick_r] @ W[:, pick_c])
